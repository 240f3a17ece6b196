/* The simulated arm inside the sim builds (stm32f405-sim, host): the plant of manip.sim —
 * coupled rigid-body dynamics (eq. 3.14-3.16, generated into plant_model.c from the
 * parameter file), the drives with back-EMF (eq. 5.13), viscous and smoothed Coulomb
 * friction (eq. 3.17), an optional spring (a stiff cable), integrated by RK4, read through
 * quantizing encoders. */
#ifndef MANIP_PLANT_H
#define MANIP_PLANT_H

#include <stdint.h>

#include "manip_config.h"

/* generated constants per joint (the rows of manip.sim.plant_kernels) */
extern const float PLANT_MOTOR_GAIN[N_JOINTS];  /* N k_phi / R [N m/V] */
extern const float PLANT_EMF_DAMPING[N_JOINTS]; /* N^2 k_phi c_phi / R [N m s/rad] */
extern const float PLANT_VISCOUS[N_JOINTS];     /* B [N m s/rad] */
extern const float PLANT_COULOMB[N_JOINTS];     /* Qc [N m] */
extern const float PLANT_ARMATURE[N_JOINTS];    /* I_rotor N^2 [kg m^2] */
extern const float PLANT_SIGN_WIDTH[N_JOINTS];  /* of tanh(dq / width) [rad/s] */
extern const float PLANT_SPRING[N_JOINTS];      /* k of a spring (a stiff cable) [N m/rad]; 0: none */
extern const float PLANT_SPRING_REST[N_JOINTS]; /* where it rests [rad] */
/* the wiring (manip.sim.Mismatch's faults): -1 where a motor's leads are swapped; each
 * encoder's counts per radian over the file's (-1 reversed, 2 counting twice) */
extern const float PLANT_MOTOR_SIGN[N_JOINTS];
extern const float PLANT_COUNT_SCALE[N_JOINTS];

/* M(q) [kg m^2] and C(q, dq) dq + G(q) [N m], generated */
void plant_terms(const float q[N_JOINTS], const float dq[N_JOINTS], float M[N_JOINTS][N_JOINTS], float h[N_JOINTS]);

struct plant {
    float q[N_JOINTS];  /* rad */
    float dq[N_JOINTS]; /* rad/s */
};

void plant_init(struct plant *p, const float q0[N_JOINTS]);

/* Advance by `dt` [s] in `substeps` RK4 steps with the voltages `u` [V] held. */
void plant_advance(struct plant *p, const float u[N_JOINTS], float dt, int substeps);

/* What the encoders read: the position in whole counts. */
void plant_counts(const struct plant *p, int32_t counts[N_JOINTS]);

#endif
