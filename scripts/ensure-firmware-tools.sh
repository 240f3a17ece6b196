#!/bin/sh
# Installs what the firmware's full test suite needs when it is missing and can be installed
# (root with apt-get): Debian's ARM toolchain (gcc-arm-none-eabi, libnewlib-arm-none-eabi)
# and qemu-system-arm. CI runs it before `make test` (.ci/run); `make test` never does: a user
# runs it (as root) to get the full suite. Never fails: without them the STM32 builds are
# skipped by `make firmware` and their tests skip and say why.
need=""
command -v arm-none-eabi-gcc >/dev/null 2>&1 || need="$need gcc-arm-none-eabi libnewlib-arm-none-eabi"
command -v qemu-system-arm >/dev/null 2>&1 || need="$need qemu-system-arm"
[ -z "$need" ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "ensure-firmware-tools: not root or no apt-get:$need missing: the STM32 firmware tests will be skipped"
    exit 0
fi
echo "ensure-firmware-tools: installing$need (Debian) for the firmware's tests"
if ! (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $need) >/tmp/manip-ensure-firmware.log 2>&1; then
    echo "ensure-firmware-tools: could not install$need (see /tmp/manip-ensure-firmware.log): those tests will be skipped"
fi
exit 0
