#include "pid.h"

#include <string.h>

void pid_init(struct pid *pid)
{
    static const float kp[N_JOINTS] = PID_KP, ki[N_JOINTS] = PID_KI, kd[N_JOINTS] = PID_KD;
    memcpy(pid->kp, kp, sizeof kp);
    memcpy(pid->ki, ki, sizeof ki);
    memcpy(pid->kd, kd, sizeof kd);
    pid_reset(pid);
}

void pid_reset(struct pid *pid)
{
    memset(pid->integral, 0, sizeof pid->integral);
    memset(pid->speed, 0, sizeof pid->speed);
    memset(pid->previous, 0, sizeof pid->previous);
    pid->primed = false;
}

void pid_prime(struct pid *pid, const float measured[N_JOINTS], const float speed[N_JOINTS])
{
    memcpy(pid->previous, measured, sizeof pid->previous);
    memcpy(pid->speed, speed, sizeof pid->speed);
    pid->primed = true;
}

void pid_forget_integral(struct pid *pid)
{
    memset(pid->integral, 0, sizeof pid->integral);
}

void pid_update(struct pid *pid, const float reference[N_JOINTS], const float measured[N_JOINTS],
                const float feedforward[N_JOINTS], const float reference_speed[N_JOINTS], float u[N_JOINTS])
{
    const float alpha = TICK_S / (SPEED_FILTER_S + TICK_S);
    for (int i = 0; i < N_JOINTS; i++) {
        float error = reference[i] - measured[i];
        if (pid->primed)
            pid->speed[i] += alpha * ((measured[i] - pid->previous[i]) / TICK_S - pid->speed[i]);
        pid->previous[i] = measured[i];
        float pid_part = pid->kp[i] * error + pid->ki[i] * pid->integral[i]
                         + pid->kd[i] * (reference_speed[i] - pid->speed[i]);
        float unsaturated = pid_part + feedforward[i];
        float out = unsaturated > SUPPLY_V ? SUPPLY_V : (unsaturated < -SUPPLY_V ? -SUPPLY_V : unsaturated);
        if (out == unsaturated || unsaturated * error < 0.0f) /* not saturated, or the error pulls back */
            pid->integral[i] += error * TICK_S;
        u[i] = out;
    }
    pid->primed = true;
}
