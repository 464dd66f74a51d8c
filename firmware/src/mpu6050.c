#include "mpu6050.h"

#include "calib_store.h"
#include "config.h"

#define G0 9.80665f             /* the MPU's g: standard gravity, m/s^2 */
#define DEG 0.017453292519943f /* rad per degree */

mpu_status_t mpu_init(uint8_t addr, uint8_t *who)
{
    uint8_t v = 0;
    *who = 0;
    twi_status_t e = twi_read_regs(addr, MPU_REG_WHO_AM_I, &v, 1);
    if (e != TWI_OK)
        return (mpu_status_t)e;
    *who = v;
    if (v != 0x68 && v != 0x71 && v != 0x73)
        return MPU_ERR_WHO_AM_I;
    static const uint8_t setup[][2] = {
        {MPU_REG_PWR_MGMT_1, 0x01},
        {MPU_REG_CONFIG, POISE_MPU_DLPF},
        {MPU_REG_SMPLRT_DIV, 0},
        {MPU_REG_GYRO_CONFIG, POISE_MPU_GYRO_FS << 3},
        {MPU_REG_ACCEL_CONFIG, POISE_MPU_ACC_FS << 3},
    };
    for (uint8_t i = 0; i < sizeof setup / sizeof setup[0]; i++) {
        e = twi_write_reg(addr, setup[i][0], &setup[i][1], 1);
        if (e != TWI_OK)
            return (mpu_status_t)e;
    }
    uint8_t rb[2];
    e = twi_read_regs(addr, MPU_REG_GYRO_CONFIG, rb, 2);
    if (e != TWI_OK)
        return (mpu_status_t)e;
    if ((rb[0] & 0x18) != (POISE_MPU_GYRO_FS << 3) || (rb[1] & 0x18) != (POISE_MPU_ACC_FS << 3))
        return MPU_ERR_WHO_AM_I;
    return MPU_OK;
}

mpu_status_t mpu_read(uint8_t addr, mpu_raw_t *raw)
{
    uint8_t b[MPU_BURST_LEN];
    twi_status_t e = twi_read_burst(addr, MPU_REG_ACCEL_XOUT_H, b, MPU_BURST_LEN);
    if (e != TWI_OK)
        return (mpu_status_t)e;
    mpu_decode(b, raw);
    return MPU_OK;
}

void mpu_decode(const uint8_t b[MPU_BURST_LEN], mpu_raw_t *raw)
{
    int16_t *w = raw->acc; /* acc[3], temp, gyr[3]: 7 big-endian words in a row */
    for (uint8_t i = 0; i < 7; i++)
        w[i] = (int16_t)(((uint16_t)b[2 * i] << 8) | b[2 * i + 1]);
}

/* One calibrated component: a . raw_lsb - c (a = row of M times the LSB size, c = row . b). */
typedef struct {
    float a[3], c;
} cal_row_t;

static cal_row_t rows[5]; /* acc1 x, acc1 z, acc2 x, acc2 z, gyro y */

/* g_x and g_z of (5.5) straight from the six raw accelerometer words: w . [raw1, raw2] - c */
typedef struct {
    float w[6], c;
} grav_row_t;

static grav_row_t grav[2];

static void make_row(cal_row_t *r, const float m[3], const float b[3], float lsb)
{
    r->c = 0.0f;
    for (uint8_t j = 0; j < 3; j++) {
        r->a[j] = m[j] * lsb;
        r->c += m[j] * b[j];
    }
}

static float apply(const cal_row_t *r, const int16_t v[3])
{
    return r->a[0] * (float)v[0] + r->a[1] * (float)v[1] + r->a[2] * (float)v[2] - r->c;
}

void mpu_calib_init(float mu)
{
    const float acc_lsb = G0 / (float)(16384 >> POISE_MPU_ACC_FS);           /* m/s^2 */
    const float gyr_lsb = DEG / (131.0f / (float)(1 << POISE_MPU_GYRO_FS)); /* rad/s */
    const cal_triad_t *a1 = &cal_triads[CAL_ACC1], *a2 = &cal_triads[CAL_ACC2];
    const cal_triad_t *g = &cal_triads[CAL_GYR];
    make_row(&rows[0], &a1->matrix[0], a1->bias, acc_lsb); /* x row */
    make_row(&rows[1], &a1->matrix[6], a1->bias, acc_lsb); /* z row */
    make_row(&rows[2], &a2->matrix[0], a2->bias, acc_lsb);
    make_row(&rows[3], &a2->matrix[6], a2->bias, acc_lsb);
    make_row(&rows[4], &g->matrix[3], g->bias, gyr_lsb); /* y row */
    const float inv = 1.0f / (1.0f - mu);
    for (uint8_t k = 0; k < 2; k++) { /* k 0: x (rows 0, 2); k 1: z (rows 1, 3) */
        const cal_row_t *r1 = &rows[k], *r2 = &rows[k + 2];
        for (uint8_t j = 0; j < 3; j++) {
            grav[k].w[j] = r1->a[j] * inv;
            grav[k].w[j + 3] = -mu * r2->a[j] * inv;
        }
        grav[k].c = (r1->c - mu * r2->c) * inv;
    }
}

void mpu_gravity(const mpu_raw_t *r1, const mpu_raw_t *r2, float *gx, float *gz, float *rate)
{
    float v[6];
    for (uint8_t j = 0; j < 3; j++) {
        v[j] = (float)r1->acc[j];
        v[j + 3] = (float)r2->acc[j];
    }
    float g[2];
    for (uint8_t k = 0; k < 2; k++) {
        const grav_row_t *r = &grav[k];
        float s = -r->c;
        for (uint8_t j = 0; j < 6; j++)
            s += r->w[j] * v[j];
        g[k] = s;
    }
    *gx = g[0];
    *gz = g[1];
    *rate = apply(&rows[4], r1->gyr);
}
