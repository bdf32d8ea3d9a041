/*
 * quadrotor -- the nonlinear 6-DOF quadrotor of Hong et al. 2023 (Electronics 12, 1526),
 * eq. (1)-(11), as a bench C model (fmus/common: FMI 2.0 and 3.0 Co-Simulation, RK4 with
 * sub-steps of at most 1 ms, FMU state get/set).
 *
 * The Python twin is bench/plants/quadrotor.py: same state order, equations and order of
 * operations, so both agree to rounding (tests/plants).  Change both together.  Value
 * references and start values come from variables.h, generated with the model descriptions by
 * bench/plants/fmu_description.py from one table and fmus/quadrotor/params.yaml.
 *
 * State x[16]: position x y z [m] (NED earth frame), body velocity u v w [m/s] (V_B),
 * Euler angles phi theta psi [rad] (ZYX), body rates p q r [rad/s], motor thrusts T1..T4 [N].
 *
 * Reconciliations of the paper relied on here (docs/design.md):
 *  - b_T = 9.134 N per M_cmd is the dynamic fit of eq. (26), which eq. (28)-(31) use (static
 *    fit 8.8381); it is a parameter (thrust_gain_n), the default from params.yaml.
 *  - Sec. 2.3 cites "(13), (14)" for the motor models; they are eq. (8) and (9), used below.
 *  - 4 b_T omega_m / m = 313.7 from the parameters, printed as 313.5 in eq. (31).
 *  - Frame and mixing (eq. 10): M1 right (+y), M2 rear (-x), M3 left (-y), M4 front (+x);
 *    M2 and M4 counter-clockwise seen from above, so their drag torque is +tau_z.
 */
#include <math.h>
#include <stddef.h>

#include "model.h"
#include "variables.h"

#define N_STATES 16
#define HALF_PI 1.57079632679489661923

enum { RIG_FREE = 0, RIG_ROLL, RIG_PITCH, RIG_YAW, RIG_ALTITUDE };

/* offsets of the inputs within the input block (VR_F_T_CMD .. VR_EFF_4) */
enum {
    IN_FT = VR_F_T_CMD - VR_FIRST_INPUT, IN_TX = VR_TAU_X_CMD - VR_FIRST_INPUT,
    IN_TY = VR_TAU_Y_CMD - VR_FIRST_INPUT, IN_TZ = VR_TAU_Z_CMD - VR_FIRST_INPUT,
    IN_M1 = VR_M1_CMD - VR_FIRST_INPUT,
    IN_FWX = VR_F_WX - VR_FIRST_INPUT, IN_FWY = VR_F_WY - VR_FIRST_INPUT,
    IN_FWZ = VR_F_WZ - VR_FIRST_INPUT, IN_TWX = VR_TAU_WX - VR_FIRST_INPUT,
    IN_TWY = VR_TAU_WY - VR_FIRST_INPUT, IN_TWZ = VR_TAU_WZ - VR_FIRST_INPUT,
    IN_EFF1 = VR_EFF_1 - VR_FIRST_INPUT
};

static void defaults(double *r)
{
    size_t i;

    for (i = 1; i < N_REALS; i++) {
        r[i] = START[i];
    }
    /* NaN = "no output computed yet": the first outputs() call records the start time */
    r[VR_T_START] = NAN;
    r[VR_LATCH_T] = NAN;
}

static int is_whole_in(double v, double lo, double hi)
{
    return v >= lo && v <= hi && v == floor(v);
}

static const char *check(const double *r)
{
    static const int positive[] = {
        VR_MASS_KG, VR_ARM_LENGTH_M, VR_IXX_KG_M2, VR_IYY_KG_M2, VR_IZZ_KG_M2,
        VR_THRUST_GAIN_N, VR_DRAG_GAIN_NM, VR_MOTOR_CUTOFF_RAD_S, VR_SPEED_GAIN_RAD_S,
        VR_THRUST_COEFF, VR_DRAG_COEFF, VR_GRAVITY_M_S2
    };
    static const char *const names[] = {
        "mass_kg must be > 0", "arm_length_m must be > 0", "ixx_kg_m2 must be > 0",
        "iyy_kg_m2 must be > 0", "izz_kg_m2 must be > 0", "thrust_gain_n must be > 0",
        "drag_gain_nm must be > 0", "motor_cutoff_rad_s must be > 0",
        "speed_gain_rad_s must be > 0", "thrust_coeff must be > 0", "drag_coeff must be > 0",
        "gravity_m_s2 must be > 0"
    };
    size_t i;
    int rig;

    for (i = 0; i < sizeof positive / sizeof positive[0]; i++) {
        /* !(v > 0) also refuses NaN */
        if (!(r[positive[i]] > 0.0) || isinf(r[positive[i]])) {
            return names[i];
        }
    }
    if (!is_whole_in(r[VR_RIG], 0, 4)) {
        return "rig must be 0 (free), 1 (roll), 2 (pitch), 3 (yaw) or 4 (altitude)";
    }
    if (!is_whole_in(r[VR_INPUT_MODE], 0, 1)) {
        return "input_mode must be 0 (commands) or 1 (motor commands)";
    }
    if (!is_whole_in(r[VR_MOTORS_AT_HOVER], 0, 1)) {
        return "motors_at_hover must be 0 or 1";
    }
    if (!(fabs(r[VR_THETA0]) < HALF_PI)) {
        return "theta0 must be within (-pi/2, pi/2): ZYX Euler angles are singular at +-90 deg";
    }
    for (i = 0; i < 4; i++) {
        if (!(r[VR_THRUST0_1 + i] >= 0.0)) {
            return "thrust0_1..thrust0_4 must be >= 0 N";
        }
    }
    rig = (int)r[VR_RIG];
    /* a rig holds every motion but its own: those initial rates must be 0 */
    if (rig != RIG_FREE) {
        if (r[VR_VX0] != 0.0 || r[VR_VY0] != 0.0 || (rig != RIG_ALTITUDE && r[VR_VZ0] != 0.0)) {
            return "a rig holds the position: vx0, vy0 (and vz0 except on the altitude rig) must be 0";
        }
        if ((rig != RIG_ROLL && r[VR_P0] != 0.0) || (rig != RIG_PITCH && r[VR_Q0] != 0.0) ||
            (rig != RIG_YAW && r[VR_R0] != 0.0)) {
            return "a rig turns about its own axis only: the other initial rates must be 0";
        }
        if (rig == RIG_ALTITUDE && (r[VR_PHI0] != 0.0 || r[VR_THETA0] != 0.0)) {
            return "the altitude rig holds the vehicle level: phi0 and theta0 must be 0";
        }
    }
    return NULL;
}

/* rows of R_zyx(phi, theta, psi) of eq. (1) */
static void rotation(double phi, double th, double psi, double R[3][3])
{
    double sph = sin(phi), cph = cos(phi), sth = sin(th), cth = cos(th);
    double sps = sin(psi), cps = cos(psi);

    R[0][0] = cps * cth;
    R[0][1] = -sps * cph + cps * sth * sph;
    R[0][2] = sps * sph + cps * sth * cph;
    R[1][0] = sps * cth;
    R[1][1] = cps * cph + sps * sth * sph;
    R[1][2] = -cps * sph + sps * sth * cph;
    R[2][0] = -sth;
    R[2][1] = cth * sph;
    R[2][2] = cth * cph;
}

static void init(double t, const double *r, double *x)
{
    double R[3][3], v[3];
    int i, j;

    (void)t;
    rotation(r[VR_PHI0], r[VR_THETA0], r[VR_PSI0], R);
    x[0] = r[VR_X0];
    x[1] = r[VR_Y0];
    x[2] = r[VR_Z0];
    v[0] = r[VR_VX0];
    v[1] = r[VR_VY0];
    v[2] = r[VR_VZ0];
    /* V_B = R^T V (eq. 1 inverted; the parameters give the earth-frame velocity) */
    for (i = 0; i < 3; i++) {
        x[3 + i] = 0.0;
        for (j = 0; j < 3; j++) {
            x[3 + i] += R[j][i] * v[j];
        }
    }
    x[6] = r[VR_PHI0];
    x[7] = r[VR_THETA0];
    x[8] = r[VR_PSI0];
    x[9] = r[VR_P0];
    x[10] = r[VR_Q0];
    x[11] = r[VR_R0];
    for (i = 0; i < 4; i++) {
        /* hover trim of eq. (13): each motor carries m g / 4 */
        x[12 + i] = r[VR_MOTORS_AT_HOVER] != 0.0 ? r[VR_MASS_KG] * r[VR_GRAVITY_M_S2] / 4.0
                                                : r[VR_THRUST0_1 + i];
    }
}

/* steady thrust eff_i b_T M_i each motor lag tends to (eq. 8), from inputs u; sat[i] = 1 when
   M_i was clamped to [0, 1] */
static void targets(const double *r, const double *u, double target[4], double sat[4])
{
    double raw[4], m;
    int i;

    if (r[VR_INPUT_MODE] == 0.0) {
        double f = u[IN_FT], tx = u[IN_TX], ty = u[IN_TY], tz = u[IN_TZ];
        /* eq. (10) */
        raw[0] = f - tx - tz;
        raw[1] = f - ty + tz;
        raw[2] = f + tx - tz;
        raw[3] = f + ty + tz;
    } else {
        for (i = 0; i < 4; i++) raw[i] = u[IN_M1 + i];
    }
    for (i = 0; i < 4; i++) {
        m = raw[i];
        sat[i] = 0.0;
        if (m < 0.0) {
            m = 0.0;
            sat[i] = 1.0;
        } else if (m > 1.0) {
            m = 1.0;
            sat[i] = 1.0;
        }
        target[i] = u[IN_EFF1 + i] * r[VR_THRUST_GAIN_N] * m;
    }
}

/* ds/dt at state s with parameters r, inputs u and motor targets (eq. 1-4, 8); a rig freezes
   the derivatives of the states it holds */
static void rhs(const double *s, const double *r, const double *u, const double target[4],
                double *d)
{
    double vu = s[3], vv = s[4], vw = s[5], phi = s[6], th = s[7], psi = s[8];
    double p = s[9], q = s[10], rr = s[11], t1 = s[12], t2 = s[13], t3 = s[14], t4 = s[15];
    double m = r[VR_MASS_KG], g = r[VR_GRAVITY_M_S2], w_m = r[VR_MOTOR_CUTOFF_RAD_S];
    double ixx = r[VR_IXX_KG_M2], iyy = r[VR_IYY_KG_M2], izz = r[VR_IZZ_KG_M2];
    double sph = sin(phi), cph = cos(phi), sth = sin(th), cth = cos(th);
    double sps = sin(psi), cps = cos(psi);
    double f_t, tau_x, tau_y, tau_z, tth;
    int rig = (int)r[VR_RIG], i;

    /* eq. (11) in terms of the thrust states: Q_i = (b_d / b_T) T_i shares the lag of eq. (9) */
    f_t = t1 + t2 + t3 + t4;
    tau_x = r[VR_ARM_LENGTH_M] * (t3 - t1);
    tau_y = r[VR_ARM_LENGTH_M] * (t4 - t2);
    tau_z = (r[VR_DRAG_GAIN_NM] / r[VR_THRUST_GAIN_N]) * (-t1 + t2 - t3 + t4);
    /* eq. (1): earth velocity = R_zyx V_B */
    d[0] = cps * cth * vu + (-sps * cph + cps * sth * sph) * vv + (sps * sph + cps * sth * cph) * vw;
    d[1] = sps * cth * vu + (cps * cph + sps * sth * sph) * vv + (-cps * sph + sps * sth * cph) * vw;
    d[2] = -sth * vu + cth * sph * vv + cth * cph * vw;
    /* eq. (3): -omega x V_B + g R^T e_z + (-f_t e_z + f_w) / m */
    d[3] = -(q * vw - rr * vv) - g * sth + u[IN_FWX] / m;
    d[4] = -(rr * vu - p * vw) + g * cth * sph + u[IN_FWY] / m;
    d[5] = -(p * vv - q * vu) + g * cth * cph + (-f_t + u[IN_FWZ]) / m;
    /* eq. (2): Euler rates = T omega_B */
    tth = sth / cth;
    d[6] = p + sph * tth * q + cph * tth * rr;
    d[7] = cph * q - sph * rr;
    d[8] = (sph * q + cph * rr) / cth;
    /* eq. (4) with the diagonal inertia */
    d[9] = (tau_x + u[IN_TWX] - (izz - iyy) * q * rr) / ixx;
    d[10] = (tau_y + u[IN_TWY] - (ixx - izz) * rr * p) / iyy;
    d[11] = (tau_z + u[IN_TWZ] - (iyy - ixx) * p * q) / izz;
    /* eq. (8): first-order motor lags */
    d[12] = w_m * (target[0] - t1);
    d[13] = w_m * (target[1] - t2);
    d[14] = w_m * (target[2] - t3);
    d[15] = w_m * (target[3] - t4);
    if (rig != RIG_FREE) {
        /* Figure 31 rigs: only one angle/rate pair (or z, w) and the motors move */
        int keep_a = rig == RIG_ALTITUDE ? 2 : 5 + rig, keep_b = rig == RIG_ALTITUDE ? 5 : 8 + rig;
        for (i = 0; i < 12; i++) {
            if (i != keep_a && i != keep_b) d[i] = 0.0;
        }
    }
}

static void derivatives(double t, const double *x, const double *r, double *dx)
{
    double target[4], sat[4];

    (void)t;
    targets(r, r + VR_FIRST_INPUT, target, sat);
    rhs(x, r, r + VR_FIRST_INPUT, target, dx);
}

/*
 * Outputs at t are computed with the inputs held over the step that ended at t, latched here
 * (FMI CS semantics: the plant has no direct feedthrough, so setting new inputs at t must not
 * change sat_i or the f_w part of acc_* before the next doStep -- otherwise every feedthrough
 * controller would close an algebraic loop).  Before the first step they follow the inputs.
 */
static void outputs(double t, const double *x, double *r)
{
    double target[4], sat[4], d[N_STATES], R[3][3];
    const double *u;
    double vu = x[3], vv = x[4], vw = x[5], p = x[9], q = x[10], rr = x[11], g;
    int i, j;

    if (isnan(r[VR_T_START])) {
        r[VR_T_START] = t;
    }
    if (t == r[VR_T_START] || t != r[VR_LATCH_T]) {
        for (i = 0; i < N_INPUTS; i++) r[VR_LATCHED + i] = r[VR_FIRST_INPUT + i];
        r[VR_LATCH_T] = t;
    }
    u = r + VR_LATCHED;
    targets(r, u, target, sat);
    rhs(x, r, u, target, d);
    rotation(x[6], x[7], x[8], R);
    r[VR_X] = x[0];
    r[VR_Y] = x[1];
    r[VR_Z] = x[2];
    /* earth-frame velocity, eq. (1) */
    for (i = 0; i < 3; i++) {
        double v = 0.0;
        for (j = 0; j < 3; j++) v += R[i][j] * x[3 + j];
        r[VR_VX + i] = v;
    }
    r[VR_PHI] = x[6];
    r[VR_THETA] = x[7];
    r[VR_PSI] = x[8];
    r[VR_P] = p;
    r[VR_Q] = q;
    r[VR_R] = rr;
    /* specific force at the IMU, body frame: V_B' + omega x V_B - g R^T e_z (V_B' as
       constrained by the rig: on an attitude rig the pivot does not move) */
    g = r[VR_GRAVITY_M_S2];
    r[VR_ACC_X] = d[3] + (q * vw - rr * vv) - g * R[2][0];
    r[VR_ACC_Y] = d[4] + (rr * vu - p * vw) - g * R[2][1];
    r[VR_ACC_Z] = d[5] + (p * vv - q * vu) - g * R[2][2];
    r[VR_HEIGHT] = -x[2];
    for (i = 0; i < 4; i++) {
        r[VR_THRUST_1 + i] = x[12 + i];
        r[VR_SAT_1 + i] = sat[i];
    }
    r[VR_HOVER_CMD] = r[VR_MASS_KG] * r[VR_GRAVITY_M_S2] / (4.0 * r[VR_THRUST_GAIN_N]);
}

const Model MODEL = {
    .n_reals = N_REALS,
    .n_states = N_STATES,
    .max_step_s = 1e-3,
    .defaults = defaults,
    .check = check,
    .init = init,
    .derivatives = derivatives,
    .outputs = outputs,
};
