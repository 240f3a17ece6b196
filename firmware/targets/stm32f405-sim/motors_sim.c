/* The arm of the simulated build: the plant of the parameter file (sim/plant.h) in place
 * of encoders and H-bridges, advanced between two ticks outside the measured part. */
#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "plant.h"

static struct plant plant;
static float applied[N_JOINTS];

void motors_init(void)
{
    const float q0[N_JOINTS] = {0};
    plant_init(&plant, q0);
}

void motors_read(int32_t counts[N_JOINTS])
{
    plant_counts(&plant, counts);
}

void motors_drive(const float volts[N_JOINTS], bool on)
{
    for (int j = 0; j < N_JOINTS; j++)
        applied[j] = on ? volts[j] : 0.0f;
}

void motors_between_ticks(void)
{
    plant_advance(&plant, applied, TICK_S, 2);
}
