/*
 * Complementary filter on one angle (3.39, innovation form), float. Same algorithm as
 * poise.fusion.complementary1d.Complementary1D (init_from_acc, no wrap):
 * theta- = theta + h w;  theta = theta- + (1 - c)(z - theta-).
 */
#ifndef POISE_COMPLEMENTARY_H
#define POISE_COMPLEMENTARY_H

#include <stdint.h>

typedef struct {
    float theta; /* rad */
    uint8_t initialized;
} complementary_t;

void complementary_reset(complementary_t *cf);

/* one_minus_c: 1 - c (0.03 for the thesis's c = 0.97). A non-finite w holds the angle. */
void complementary_step(complementary_t *cf, float one_minus_c, float w, float z,
                        uint8_t z_valid, float h);

#endif
