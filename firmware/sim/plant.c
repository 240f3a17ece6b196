#include "plant.h"

#include <math.h>
#include <string.h>

static const int32_t COUNTS[N_JOINTS] = COUNTS_PER_REV;

void plant_init(struct plant *p, const float q0[N_JOINTS])
{
    memcpy(p->q, q0, sizeof p->q);
    memset(p->dq, 0, sizeof p->dq);
}

/* Solve A x = b for a small symmetric positive definite A (Cholesky). */
static void solve_spd(float A[N_JOINTS][N_JOINTS], const float b[N_JOINTS], float x[N_JOINTS])
{
    float L[N_JOINTS][N_JOINTS] = {{0}};
    for (int i = 0; i < N_JOINTS; i++) {
        for (int j = 0; j <= i; j++) {
            float s = A[i][j];
            for (int k = 0; k < j; k++)
                s -= L[i][k] * L[j][k];
            L[i][j] = i == j ? sqrtf(s) : s / L[j][j];
        }
    }
    for (int i = 0; i < N_JOINTS; i++) { /* L y = b */
        float s = b[i];
        for (int k = 0; k < i; k++)
            s -= L[i][k] * x[k];
        x[i] = s / L[i][i];
    }
    for (int i = N_JOINTS - 1; i >= 0; i--) { /* L^T x = y */
        float s = x[i];
        for (int k = i + 1; k < N_JOINTS; k++)
            s -= L[k][i] * x[k];
        x[i] = s / L[i][i];
    }
}

/* ddq under voltages u (manip.sim.plant_kernels.acceleration). */
static void acceleration(const float q[N_JOINTS], const float dq[N_JOINTS], const float u[N_JOINTS],
                         float ddq[N_JOINTS])
{
    float M[N_JOINTS][N_JOINTS], h[N_JOINTS], rhs[N_JOINTS];
    plant_terms(q, dq, M, h);
    for (int i = 0; i < N_JOINTS; i++) {
        float v = dq[i];
        M[i][i] += PLANT_ARMATURE[i];
        float drive = PLANT_MOTOR_GAIN[i] * PLANT_MOTOR_SIGN[i] * u[i] - PLANT_EMF_DAMPING[i] * v;
        float friction = PLANT_VISCOUS[i] * v + PLANT_COULOMB[i] * tanhf(v / PLANT_SIGN_WIDTH[i]);
        float spring = -PLANT_SPRING[i] * (q[i] - PLANT_SPRING_REST[i]);
        rhs[i] = drive - friction + spring - h[i];
    }
    solve_spd(M, rhs, ddq);
}

static void rk4_step(struct plant *p, const float u[N_JOINTS], float dt)
{
    float k1[N_JOINTS], k2[N_JOINTS], k3[N_JOINTS], k4[N_JOINTS];
    float q2[N_JOINTS], v2[N_JOINTS], q3[N_JOINTS], v3[N_JOINTS], q4[N_JOINTS], v4[N_JOINTS];
    acceleration(p->q, p->dq, u, k1);
    for (int i = 0; i < N_JOINTS; i++) {
        q2[i] = p->q[i] + 0.5f * dt * p->dq[i];
        v2[i] = p->dq[i] + 0.5f * dt * k1[i];
    }
    acceleration(q2, v2, u, k2);
    for (int i = 0; i < N_JOINTS; i++) {
        q3[i] = p->q[i] + 0.5f * dt * v2[i];
        v3[i] = p->dq[i] + 0.5f * dt * k2[i];
    }
    acceleration(q3, v3, u, k3);
    for (int i = 0; i < N_JOINTS; i++) {
        q4[i] = p->q[i] + dt * v3[i];
        v4[i] = p->dq[i] + dt * k3[i];
    }
    acceleration(q4, v4, u, k4);
    for (int i = 0; i < N_JOINTS; i++) {
        p->q[i] += dt / 6.0f * (p->dq[i] + 2.0f * v2[i] + 2.0f * v3[i] + v4[i]);
        p->dq[i] += dt / 6.0f * (k1[i] + 2.0f * k2[i] + 2.0f * k3[i] + k4[i]);
    }
}

void plant_advance(struct plant *p, const float u[N_JOINTS], float dt, int substeps)
{
    for (int k = 0; k < substeps; k++)
        rk4_step(p, u, dt / (float)substeps);
}

void plant_counts(const struct plant *p, int32_t counts[N_JOINTS])
{
    for (int j = 0; j < N_JOINTS; j++)
        counts[j] = (int32_t)lroundf(p->q[j] * PLANT_COUNT_SCALE[j] * (float)COUNTS[j] / 6.28318530717958647692f);
}
