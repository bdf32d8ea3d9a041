/* Vehicle truth kernel: fixed-step RK4 of the paper's quadrotor (Hong et al. 2023, eq. 1-11) with
 * the truth's hidden effects, and the continuous part of the sensors.
 *
 * Parameter (P_*) and state (X_*) indices are #defined by kernel.py, which prepends them to this
 * source before compiling, so the two sides cannot disagree.
 *
 * One call advances the state by nsub steps of h seconds.  The controller's axis commands
 * (f_t, tau_x, tau_y, tau_z) are read from u_hist (one row per control tick of period P_TC,
 * zero-order hold) after each axis's delay; the input-side effects, the mixing (eq. 10) and the
 * [0, 1] clamp then give the four motor commands, constant over one RK4 step (taken at its
 * midpoint).  The BNO055-like fusion output is latched into `latch` at fusion instants. */
#include <math.h>
#include <string.h>

static const double MX[4] = {0.0, -1.0, 0.0, 1.0};   /* motor x / r: M1 right, M2 rear, M3 left, M4 front */
static const double MY[4] = {1.0, 0.0, -1.0, 0.0};
static const double SPIN[4] = {-1.0, 1.0, -1.0, 1.0}; /* sign of each motor's drag torque about +z */

static double sgn(double v) { return (v > 0) - (v < 0); }

/* rotation body -> NED, ZYX Euler (the paper's R) */
static void rot_zyx(double ph, double th, double ps, double R[9]) {
    double cf = cos(ph), sf = sin(ph), ct = cos(th), st = sin(th), cp = cos(ps), sp = sin(ps);
    R[0] = cp * ct; R[1] = -sp * cf + cp * st * sf; R[2] = sp * sf + cp * st * cf;
    R[3] = sp * ct; R[4] = cp * cf + sp * st * sf;  R[5] = -cp * sf + sp * st * cf;
    R[6] = -st;     R[7] = ct * sf;                 R[8] = ct * cf;
}

static void cross(const double a[3], const double b[3], double c[3]) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* The sensors' continuous inputs (before the sensors' own lags): fused-attitude Euler of the IMU
 * frame plus the bias-driven fusion error, gyro, accelerometer (IMU frame) and height. */
static void sensor_inputs(const double *P, const double *x, const double *acc_b,
                          const double *omdot, double y[10]) {
    const double *M = P + P_MOUNT;           /* body <- IMU rotation matrix, row-major */
    double R[9], Ri[9];
    rot_zyx(x[X_PHI], x[X_THETA], x[X_PSI], R);
    if (P[P_MOUNT_ON] != 0.0) {
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                Ri[3 * i + j] = R[3 * i] * M[j] + R[3 * i + 1] * M[3 + j] + R[3 * i + 2] * M[6 + j];
        y[0] = atan2(Ri[7], Ri[8]);
        y[1] = -asin(fmax(-1.0, fmin(1.0, Ri[6])));
        y[2] = atan2(Ri[3], Ri[0]);
    } else {
        y[0] = x[X_PHI]; y[1] = x[X_THETA]; y[2] = x[X_PSI];
    }
    y[0] += x[X_FERR]; y[1] += x[X_FERR + 1]; y[2] += x[X_FERR + 2];
    /* IMU at the geometric centre: lever arm r = -r_cg from the centre of mass */
    double rim[3] = {-P[P_CGX], -P[P_CGY], 0.0}, w[3] = {x[X_P], x[X_Q], x[X_R]}, t1[3], t2[3], t3[3];
    cross(omdot, rim, t1);
    cross(w, rim, t2);
    cross(w, t2, t3);
    double fb[3] = {acc_b[0] + t1[0] + t3[0], acc_b[1] + t1[1] + t3[1], acc_b[2] + t1[2] + t3[2]};
    for (int i = 0; i < 3; i++) {
        y[3 + i] = M[i] * w[0] + M[3 + i] * w[1] + M[6 + i] * w[2] + P[P_GBIAS + i];
        y[6 + i] = M[i] * fb[0] + M[3 + i] * fb[1] + M[6 + i] * fb[2] + P[P_ABIAS + i];
    }
    int ma = (int)P[P_MODE_AXIS];
    if (ma >= 0) { y[ma] += x[X_MODE]; y[3 + ma] += x[X_MODE + 1]; }
    y[9] = -x[X_Z];
}

/* Time derivative of the continuous state.  mc: motor commands (clamped), t: time [s],
 * wind: external force (body, N) and torque (N m).  Writes the body acceleration seen by the
 * accelerometer (kinematic acceleration minus gravity, at the centre of mass) to acc_b and
 * the angular acceleration to omdot. */
static void deriv(const double *P, const double *x, const double mc[4], double t,
                  const double wind[6], double *dx, double acc_b[3], double omdot[3]) {
    memset(dx, 0, sizeof(double) * NX_CONT);
    double R[9];
    double ph = x[X_PHI], th = x[X_THETA];
    rot_zyx(ph, th, x[X_PSI], R);
    double r = P[P_ARM], bT = P[P_BT], ratio = P[P_BD] / P[P_BT];
    double gain = 1.0 + P[P_DRIFT] * (t - P[P_DRIFT_T0]);   /* from the record start */
    double h = -x[X_Z];
    double ge = 1.0;
    if (P[P_GE_R] > 0.0) {   /* Cheeseman-Bennett ground effect, capped to keep it finite */
        double k = P[P_GE_R] / (4.0 * fmax(h, 1e-3));
        ge = 1.0 / (1.0 - fmin(k * k, 0.5));
    }
    double F[3] = {wind[0], wind[1], wind[2]}, tau[3] = {wind[3], wind[4], wind[5]};
    double hz = 0.0, hzdot = 0.0;   /* rotor angular momentum along body z and its rate */
    for (int i = 0; i < 4; i++) {
        double m = mc[i];
        double tss = P[P_EFF + i] * gain * bT * m;
        if (P[P_FLEX] != 0.0) tss *= 1.0 - P[P_FLEX] * (m - P[P_FLEX_MH]);
        double Ti = x[X_T + i];
        dx[X_T + i] = P[P_WM + i] * (tss - Ti);
        double d[3] = {0.0, 0.0, -1.0};
        if ((int)P[P_TILT_MOTOR] == i) {   /* thrust tilted towards the tangential direction */
            double sa = sin(P[P_TILT]), ca = cos(P[P_TILT]);
            d[0] = -MY[i] * sa; d[1] = MX[i] * sa; d[2] = -ca;
        }
        double Fi = ge * Ti;
        double ri[3] = {MX[i] * r - P[P_CGX], MY[i] * r - P[P_CGY], 0.0}, fv[3], ti[3];
        for (int k = 0; k < 3; k++) { fv[k] = Fi * d[k]; F[k] += fv[k]; }
        cross(ri, fv, ti);
        for (int k = 0; k < 3; k++) tau[k] += ti[k] - SPIN[i] * ratio * Ti * d[k];
        if (P[P_JR] > 0.0) {   /* rotor spins opposite to its drag torque on the body */
            double Tp = fmax(Ti, 1e-6), om = sqrt(Tp / P[P_KT]);
            hz += -SPIN[i] * P[P_JR] * om;
            hzdot += -SPIN[i] * P[P_JR] * dx[X_T + i] / (2.0 * sqrt(P[P_KT] * Tp));
        }
    }
    double w[3] = {x[X_P], x[X_Q], x[X_R]}, I[3] = {P[P_IXX], P[P_IYY], P[P_IZZ]};
    double Iw[3] = {I[0] * w[0], I[1] * w[1], I[2] * w[2]}, g3[3];
    Iw[2] += hz;   /* total angular momentum: body plus rotors (zero unless rotor inertia is on) */
    cross(w, Iw, g3);
    double tq[3];
    for (int k = 0; k < 3; k++) {
        tq[k] = tau[k] - g3[k] - P[P_DLIN + k] * w[k] - P[P_DQUAD + k] * fabs(w[k]) * w[k]
                - P[P_VISC + k] * I[k] * w[k];
    }
    tq[2] -= hzdot;
    for (int k = 0; k < 3; k++) {
        double a = tq[k] / I[k];
        double c = P[P_COUL + k];
        if (c > 0.0) {   /* Karnopp: held while stuck and the applied acceleration is within c */
            if (x[X_STUCK + k] != 0.0) a = fabs(a) <= c ? 0.0 : a - c * sgn(a);
            else a -= c * sgn(w[k]);
        }
        omdot[k] = a * P[P_FREE + 3 + k];
    }
    /* translational, eq. 3 (body velocity) and eq. 1 */
    double u[3] = {x[X_U], x[X_V], x[X_W]}, wu[3];
    cross(w, u, wu);
    double m = P[P_MASS], g = P[P_G];
    double gb[3] = {g * R[6], g * R[7], g * R[8]};   /* g R^T e_z */
    for (int k = 0; k < 3; k++) {
        double a = (-wu[k] + gb[k] + F[k] / m) * P[P_FREE + k];
        dx[X_U + k] = a;
        acc_b[k] = a + wu[k] - gb[k];
    }
    for (int k = 0; k < 3; k++)
        dx[X_X + k] = R[3 * k] * u[0] + R[3 * k + 1] * u[1] + R[3 * k + 2] * u[2];
    /* Euler kinematics, eq. 2 */
    double sf = sin(ph), cf = cos(ph), tt = tan(th), ct = cos(th);
    dx[X_PHI] = w[0] + sf * tt * w[1] + cf * tt * w[2];
    dx[X_THETA] = cf * w[1] - sf * w[2];
    dx[X_PSI] = (sf * w[1] + cf * w[2]) / ct;
    for (int k = 0; k < 3; k++) dx[X_P + k] = omdot[k];
    /* IMU board mode, driven by the body's angular acceleration about its axis */
    int ma = (int)P[P_MODE_AXIS];
    if (ma >= 0) {
        double wn = P[P_MODE_WN];
        dx[X_MODE] = x[X_MODE + 1];
        dx[X_MODE + 1] = -2.0 * P[P_MODE_ZETA] * wn * x[X_MODE + 1] - wn * wn * x[X_MODE]
                         - P[P_MODE_GAIN] * omdot[ma];
    }
    /* fusion error driven by the sensor biases: a complementary filter's view (ours) */
    double gbias[3] = {P[P_GBIAS], P[P_GBIAS + 1], P[P_GBIAS + 2]};
    double eacc[3] = {-P[P_ABIAS + 1] / g, P[P_ABIAS] / g, 0.0};
    double wc[3] = {P[P_FWC_RP], P[P_FWC_RP], P[P_FWC_Y]};
    for (int k = 0; k < 3; k++)
        dx[X_FERR + k] = gbias[k] - wc[k] * (x[X_FERR + k] - eacc[k]);
    /* sensor lags: fusion lag on the Euler output, then the effect's lag on any output */
    double y[10];
    sensor_inputs(P, x, acc_b, omdot, y);
    for (int k = 0; k < 3; k++) {
        double wf = P[P_FLAG];
        dx[X_FLAG + k] = wf > 0.0 ? wf * (y[k] - x[X_FLAG + k]) : 0.0;
        if (wf > 0.0) y[k] = x[X_FLAG + k];
    }
    for (int k = 0; k < 10; k++) {
        double wl = P[P_LAG + k];
        dx[X_LAG + k] = wl > 0.0 ? wl * (y[k] - x[X_LAG + k]) : 0.0;
    }
}

/* Sensor outputs after the lags (what a sample of the sensors reads now). */
static void sensor_outputs(const double *P, const double *x, const double *acc_b,
                           const double *omdot, double y[10]) {
    sensor_inputs(P, x, acc_b, omdot, y);
    if (P[P_FLAG] > 0.0) for (int k = 0; k < 3; k++) y[k] = x[X_FLAG + k];
    for (int k = 0; k < 10; k++) if (P[P_LAG + k] > 0.0) y[k] = x[X_LAG + k];
}

/* Command path of one axis at time t: delay (read u_hist), then the input-side effects. */
static double axis_command(const double *P, double *x, const double *u_hist, int k_now, int a,
                           double t, double h) {
    double td = t - P[P_DELAY + a];
    double u;
    if (td < 0.0) u = P[P_U0 + a];
    else {
        int k = (int)floor(td / P[P_TC] + 1e-9);
        if (k > k_now) k = k_now;
        u = u_hist[4 * k + a];
    }
    u = u * P[P_IGAIN + a] + P[P_IBIAS + a];
    double dz = P[P_IDEAD + a] * 0.5;
    if (dz > 0.0) u = fabs(u) <= dz ? 0.0 : u - dz * sgn(u);
    double bw = P[P_IBACK + a] * 0.5;
    if (bw > 0.0) {
        double y = x[X_BACK + a];
        if (u - y > bw) y = u - bw; else if (u - y < -bw) y = u + bw;
        x[X_BACK + a] = y; u = y;
    }
    double wl = P[P_ILAG + a];
    if (wl > 0.0) {   /* exact for the input held over the step */
        double y = x[X_ALAG + a];
        y += (1.0 - exp(-wl * h)) * (u - y);
        x[X_ALAG + a] = y; u = y;
    }
    double rl = P[P_IRATE + a];
    if (rl > 0.0) {
        double y = x[X_RATE + a], step = rl * h;
        y += fmax(-step, fmin(step, u - y));
        x[X_RATE + a] = y; u = y;
    }
    double sat = P[P_ISAT + a];
    if (sat > 0.0) u = fmax(-sat, fmin(sat, u));
    return u;
}

/* Advance nsub RK4 steps from time t0.  u_hist: (k_now+1) x 4 axis commands; wind: one row
 * of 6 per tick (or NULL).  latch: [count, time, phi, theta, psi] of the last fusion output;
 * fusion instants are every P_FUS_N steps from step P_FUS_PH of the record.  out: the ten
 * sensor outputs at the end.  Returns the number of the step reached. */
long vt_advance(const double *P, double *x, long step0, int nsub, const double *u_hist, int k_now,
                const double *wind, double *latch, double *out) {
    double h = P[P_H];
    double k1[NX_CONT], k2[NX_CONT], k3[NX_CONT], k4[NX_CONT], xt[NX_ALL];
    double acc[3], omd[3], mc[4], u[4];
    const double zero6[6] = {0, 0, 0, 0, 0, 0};
    long step = step0;
    for (int s = 0; s < nsub; s++, step++) {
        double t = step * h;
        for (int a = 0; a < 4; a++) u[a] = axis_command(P, x, u_hist, k_now, a, t + 0.5 * h, h);
        /* mixing, eq. 10 (rows M1..M4 of f, tau_x, tau_y, tau_z), each clamped to [0, 1] */
        mc[0] = u[0] - u[1] - u[3];
        mc[1] = u[0] - u[2] + u[3];
        mc[2] = u[0] + u[1] - u[3];
        mc[3] = u[0] + u[2] + u[3];
        for (int i = 0; i < 4; i++) mc[i] = fmax(0.0, fmin(1.0, mc[i]));
        const double *wd = wind ? wind + 6 * k_now : zero6;
        memcpy(xt, x, sizeof(double) * NX_ALL);
        deriv(P, x, mc, t, wd, k1, acc, omd);
        for (int i = 0; i < NX_CONT; i++) xt[i] = x[i] + 0.5 * h * k1[i];
        deriv(P, xt, mc, t + 0.5 * h, wd, k2, acc, omd);
        for (int i = 0; i < NX_CONT; i++) xt[i] = x[i] + 0.5 * h * k2[i];
        deriv(P, xt, mc, t + 0.5 * h, wd, k3, acc, omd);
        for (int i = 0; i < NX_CONT; i++) xt[i] = x[i] + h * k3[i];
        deriv(P, xt, mc, t + h, wd, k4, acc, omd);
        double wprev[3] = {x[X_P], x[X_Q], x[X_R]};
        for (int i = 0; i < NX_CONT; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        for (int k = 0; k < 3; k++) {   /* Karnopp: a sliding axis that reverses sticks; */
            if (P[P_COUL + k] <= 0.0) continue;   /* a stuck one that moved broke away */
            if (x[X_STUCK + k] != 0.0) {
                if (x[X_P + k] != 0.0) x[X_STUCK + k] = 0.0;
            } else if (wprev[k] * x[X_P + k] <= 0.0) {
                x[X_P + k] = 0.0;
                x[X_STUCK + k] = 1.0;
            }
        }
        long nstep = step + 1;
        if (P[P_FUS_N] > 0 && nstep >= (long)P[P_FUS_PH] &&
            (nstep - (long)P[P_FUS_PH]) % (long)P[P_FUS_N] == 0) {
            double y[10];
            deriv(P, x, mc, (nstep) * h, wd, k1, acc, omd);
            sensor_outputs(P, x, acc, omd, y);
            latch[0] += 1.0; latch[1] = nstep * h;
            latch[2] = y[0]; latch[3] = y[1]; latch[4] = y[2];
        }
        x[X_MC] = mc[0]; x[X_MC + 1] = mc[1]; x[X_MC + 2] = mc[2]; x[X_MC + 3] = mc[3];
    }
    deriv(P, x, mc, step * h, wind ? wind + 6 * k_now : zero6, k1, acc, omd);
    sensor_outputs(P, x, acc, omd, out);
    return step;
}
