#!/bin/sh
# Installs Debian's chromium for the 3D view's browser test when it is missing and can be
# installed (root with apt-get). CI runs it before `make test` (.ci/run); `make test` never
# does: a user runs it (as root) to get the full suite. Never fails: without a browser that
# one test is skipped and says why.
command -v chromium >/dev/null 2>&1 && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "ensure-browser: not root or no apt-get: the browser test will be skipped"
    exit 0
fi
echo "ensure-browser: installing chromium (Debian) for the 3D view's browser test"
if ! (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) >/tmp/manip-ensure-browser.log 2>&1; then
    echo "ensure-browser: chromium could not be installed (see /tmp/manip-ensure-browser.log): the browser test will be skipped"
fi
exit 0
