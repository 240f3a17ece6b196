/* The discrete PID of every joint, as manip.kernels.pid_step: derivative on the filtered
 * measured speed (no kick on reference steps) plus the planned speed when it is known,
 * conditional integration (no wind-up), the output clamped to the supply. */
#ifndef MANIP_PID_H
#define MANIP_PID_H

#include <stdbool.h>

#include "manip_config.h"

struct pid {
    float kp[N_JOINTS], ki[N_JOINTS], kd[N_JOINTS]; /* V/rad, V/(rad s), V s/rad */
    float integral[N_JOINTS];                      /* rad s */
    float speed[N_JOINTS];                         /* rad/s, the filtered measured speed */
    float previous[N_JOINTS];                      /* rad, the last measurement */
    bool primed;                                   /* a previous measurement exists */
};

void pid_init(struct pid *pid);

/* Forget the integral and the speed filter's history (a fresh start). */
void pid_reset(struct pid *pid);

/* Start the speed filter from a known motion: the loop takes over a moving joint at its
 * measured position [rad] and speed [rad/s] (no derivative kick from a filter at zero). */
void pid_prime(struct pid *pid, const float measured[N_JOINTS], const float speed[N_JOINTS]);
/* Zero the integral only (a new hold pose); the speed filter keeps running. */
void pid_forget_integral(struct pid *pid);

/* One update of period TICK_S: the voltages [V] into u (clamped to +-SUPPLY_V). */
void pid_update(struct pid *pid, const float reference[N_JOINTS], const float measured[N_JOINTS],
                const float feedforward[N_JOINTS], const float reference_speed[N_JOINTS], float u[N_JOINTS]);

#endif
