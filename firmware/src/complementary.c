#include "complementary.h"

#include <math.h>

void complementary_reset(complementary_t *cf)
{
    cf->theta = 0.0f;
    cf->initialized = 0;
}

void complementary_step(complementary_t *cf, float one_minus_c, float w, float z,
                        uint8_t z_valid, float h)
{
    if (isfinite(w))
        cf->theta += h * w;
    if (z_valid) {
        if (cf->initialized) {
            cf->theta += one_minus_c * (z - cf->theta);
        } else {
            cf->theta = z;
            cf->initialized = 1;
        }
    }
}
