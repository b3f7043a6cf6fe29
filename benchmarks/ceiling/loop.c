/* The batched paper loop (EESO, docs/reference/contracts.md) hand-written for speed: the machine's ceiling.
 *
 * Same sequence per sample as eeso and benchmarks/anchors/plain.py: measure, heading
 * point, U = -kp e - kd z2 - z3, tau = Pi^-1 U, forward-Euler observer on y = e, RK4 of
 * the plant with tau held and d at t, t + Ts/2, t + Ts; rms/max error streamed over the
 * steady-state window; a robot whose error reaches the threshold stops as diverged.
 *
 * Speed: robots in blocks of BLOCK lanes held as structure of arrays (one SIMD lane per
 * robot, the lane loop vectorised with `omp simd`), sin/cos by a branch-free polynomial
 * (Cody-Waite reduction by pi/2 with FMA, Taylor polynomials to degree 15/16 on
 * [-pi/4, pi/4]: error below 1e-16 there), robot-independent inputs (reference and
 * disturbance at each sample) computed once per run, blocks spread over threads with
 * OpenMP. Built by benchmarks/anchors/ceiling.py with the system compiler;
 * -DEESO_LIBM_TRIG builds the same loop with libm's sin/cos instead, for comparison.
 *
 * p[14] = (m, j, r, R, l, kp, kd, beta1, beta2, beta3, radius, omega, d_amplitude, dt).
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#ifndef BLOCK
#define BLOCK 32
#endif

/* pi/2 = PIO2_HI + PIO2_MID + PIO2_LO (each the double nearest the remainder) */
#define PIO2_HI 1.5707963267948966
#define PIO2_MID 6.123233995736766e-17
#define PIO2_LO -1.4973849048591698e-33
#define TWO_OVER_PI 0.6366197723675814

#ifdef EESO_LIBM_TRIG
/* the comparison build: libm's scalar sin/cos (the lane loop then does not vectorise) */
static inline void sincos_poly(double x, double *s, double *c)
{
    *s = sin(x);
    *c = cos(x);
}
#else
#pragma omp declare simd notinbranch
static inline void sincos_poly(double x, double *s, double *c)
{
    double q = floor(x * TWO_OVER_PI + 0.5);
    double r = fma(-q, PIO2_HI, x);
    r = fma(-q, PIO2_MID, r);
    r = fma(-q, PIO2_LO, r);
    double r2 = r * r;
    double ps = -1.0 / 1307674368000.0;
    ps = fma(ps, r2, 1.0 / 6227020800.0);
    ps = fma(ps, r2, -1.0 / 39916800.0);
    ps = fma(ps, r2, 1.0 / 362880.0);
    ps = fma(ps, r2, -1.0 / 5040.0);
    ps = fma(ps, r2, 1.0 / 120.0);
    ps = fma(ps, r2, -1.0 / 6.0);
    double sr = fma(r * r2, ps, r);
    double pc = 1.0 / 20922789888000.0;
    pc = fma(pc, r2, -1.0 / 87178291200.0);
    pc = fma(pc, r2, 1.0 / 479001600.0);
    pc = fma(pc, r2, -1.0 / 3628800.0);
    pc = fma(pc, r2, 1.0 / 40320.0);
    pc = fma(pc, r2, -1.0 / 720.0);
    pc = fma(pc, r2, 1.0 / 24.0);
    pc = fma(pc, r2, -0.5);
    double cr = fma(r2, pc, 1.0);
    int64_t quadrant = (int64_t)q & 3;
    double sw = (quadrant & 1) ? cr : sr;   /* odd quadrants swap sin and cos */
    double cw = (quadrant & 1) ? sr : cr;
    *s = (quadrant & 2) ? -sw : sw;
    *c = ((quadrant + 1) & 2) ? -cw : cw;
}
#endif

/* sin and cos of n angles (for the accuracy test). */
void eeso_sincos(const double *x, double *s, double *c, int64_t n)
{
    for (int64_t i = 0; i < n; i++)
        sincos_poly(x[i], &s[i], &c[i]);
}

/* tab[5 k + (0..4)] = r_x(t_k), r_y(t_k), d(t_k), d(t_k + Ts/2), d(t_k + Ts) */
static double *inputs_table(const double *p, int64_t n_steps)
{
    double *tab = malloc(sizeof(double) * 5 * (size_t)(n_steps + 1));
    if (!tab)
        return NULL;
    const double radius = p[10], omega = p[11], amp = p[12], dt = p[13];
    for (int64_t k = 0; k <= n_steps; k++) {
        double t = (double)k * dt;
        tab[5 * k + 0] = radius * cos(omega * t);
        tab[5 * k + 1] = radius * sin(omega * t);
        tab[5 * k + 2] = amp * sin(t);
        tab[5 * k + 3] = amp * sin(t + 0.5 * dt);
        tab[5 * k + 4] = amp * sin(t + dt);
    }
    return tab;
}

static void run_block(const double *p, const double *tab, int64_t n_steps, int64_t first_steady,
                      double thr2, const double *x0, const double *y0, const double *phi0,
                      int64_t i0, int64_t n, double *rms, double *max_e, int64_t *diverged)
{
    const double m = p[0], j = p[1], r = p[2], R = p[3], l = p[4], kp = p[5], kd = p[6];
    const double b1 = p[7], b2 = p[8], b3 = p[9], h = p[13];
    const double hh = 0.5 * h, h6 = h / 6.0, dt = h;
    const double cf = 0.5 * m * r, cd = 0.5 * j * r / (l * R);
    const double im = 1.0 / (m * r), ij = R / (j * r);
    double x[BLOCK], y[BLOCK], ph[BLOCK], v[BLOCK], w[BLOCK];
    double z1x[BLOCK], z1y[BLOCK], z2x[BLOCK], z2y[BLOCK], z3x[BLOCK], z3y[BLOCK];
    double se[BLOCK], cnt[BLOCK], me[BLOCK], dk[BLOCK];

    for (int i = 0; i < BLOCK; i++) {
        int64_t g = i0 + (i < n ? i : n - 1); /* pad the block with the last robot */
        x[i] = x0[g]; y[i] = y0[g]; ph[i] = phi0[g]; v[i] = 0.0; w[i] = 0.0;
        double s, c;
        sincos_poly(ph[i], &s, &c);
        z1x[i] = x[i] + l * c - tab[0];
        z1y[i] = y[i] + l * s - tab[1];
        z2x[i] = z2y[i] = z3x[i] = z3y[i] = 0.0;
        se[i] = cnt[i] = me[i] = 0.0;
        dk[i] = -1.0;
    }
    for (int64_t k = 0; k <= n_steps; k++) {
        const double rx = tab[5 * k], ry = tab[5 * k + 1];
        const double d0 = tab[5 * k + 2], d1 = tab[5 * k + 3], d2 = tab[5 * k + 4];
        const double steady = k >= first_steady ? 1.0 : 0.0;
        const double kk = (double)k;
        const int last = k == n_steps;
#pragma omp simd
        for (int i = 0; i < BLOCK; i++) {
            double s, c;
            sincos_poly(ph[i], &s, &c);
            double ex = x[i] + l * c - rx, ey = y[i] + l * s - ry;
            double e2 = ex * ex + ey * ey;
            int alive = dk[i] < 0.0;
            int ok = alive && e2 < thr2;
            dk[i] = (alive && !ok) ? kk : dk[i];
            double add = (ok && steady > 0.0) ? 1.0 : 0.0;
            se[i] += add * e2;
            cnt[i] += add;
            me[i] = (add > 0.0 && e2 > me[i]) ? e2 : me[i];
            if (!last) {
                double ux = -kp * ex - kd * z2x[i] - z3x[i];
                double uy = -kp * ey - kd * z2y[i] - z3y[i];
                double uf = c * ux + s * uy, un = c * uy - s * ux;
                double tr = cf * uf + cd * un, tl = cf * uf - cd * un;
                double ix = ex - z1x[i], iy = ey - z1y[i];
                double nz1x = z1x[i] + dt * (z2x[i] + b1 * ix), nz1y = z1y[i] + dt * (z2y[i] + b1 * iy);
                double nz2x = z2x[i] + dt * (ux + z3x[i] + b2 * ix);
                double nz2y = z2y[i] + dt * (uy + z3y[i] + b2 * iy);
                double nz3x = z3x[i] + dt * (b3 * ix), nz3y = z3y[i] + dt * (b3 * iy);
                /* RK4; the plant rhs: v', w' do not depend on the state */
                double av = (tr + tl) * im, aw = ij * (tr - tl);
                double xa = x[i], ya = y[i], pa = ph[i], va = v[i], wa = w[i];
                double k1x = va * c, k1y = va * s, k1p = wa, k1v = av + d0, k1w = aw - d0;
                double vb = va + hh * k1v, pb = pa + hh * k1p, sb, cb;
                sincos_poly(pb, &sb, &cb);
                double k2x = vb * cb, k2y = vb * sb, k2p = wa + hh * k1w, k2v = av + d1, k2w = aw - d1;
                double vc = va + hh * k2v, pc = pa + hh * k2p, sc, cc;
                sincos_poly(pc, &sc, &cc);
                double k3x = vc * cc, k3y = vc * sc, k3p = wa + hh * k2w, k3v = av + d1, k3w = aw - d1;
                double vd = va + h * k3v, pd = pa + h * k3p, sd, cdd;
                sincos_poly(pd, &sd, &cdd);
                double k4x = vd * cdd, k4y = vd * sd, k4p = wa + h * k3w, k4v = av + d2, k4w = aw - d2;
                double keep = ok ? 1.0 : 0.0; /* a diverged robot's lane stops moving */
                x[i] = xa + keep * h6 * (k1x + 2.0 * (k2x + k3x) + k4x);
                y[i] = ya + keep * h6 * (k1y + 2.0 * (k2y + k3y) + k4y);
                ph[i] = pa + keep * h6 * (k1p + 2.0 * (k2p + k3p) + k4p);
                v[i] = va + keep * h6 * (k1v + 2.0 * (k2v + k3v) + k4v);
                w[i] = wa + keep * h6 * (k1w + 2.0 * (k2w + k3w) + k4w);
                z1x[i] = ok ? nz1x : z1x[i]; z1y[i] = ok ? nz1y : z1y[i];
                z2x[i] = ok ? nz2x : z2x[i]; z2y[i] = ok ? nz2y : z2y[i];
                z3x[i] = ok ? nz3x : z3x[i]; z3y[i] = ok ? nz3y : z3y[i];
            }
        }
    }
    for (int i = 0; i < n && i < BLOCK; i++) {
        rms[i0 + i] = cnt[i] > 0.0 ? sqrt(se[i] / cnt[i]) : NAN;
        max_e[i0 + i] = cnt[i] > 0.0 ? sqrt(me[i]) : NAN;
        diverged[i0 + i] = (int64_t)dk[i];
    }
}

/* Run n robots; returns 0, or -1 when out of memory. threads <= 0: the OpenMP default. */
int eeso_batch(const double *p, int64_t n_steps, int64_t first_steady, double thr2,
               const double *x0, const double *y0, const double *phi0, int64_t n,
               double *rms, double *max_e, int64_t *diverged, int threads)
{
    double *tab = inputs_table(p, n_steps);
    if (!tab)
        return -1;
    int64_t blocks = (n + BLOCK - 1) / BLOCK;
#ifdef _OPENMP
    if (threads <= 0)
        threads = omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
#endif
    for (int64_t b = 0; b < blocks; b++)
        run_block(p, tab, n_steps, first_steady, thr2, x0, y0, phi0, b * BLOCK,
                  n - b * BLOCK, rms, max_e, diverged);
    free(tab);
    return 0;
}

int eeso_block(void) { return BLOCK; }

int eeso_openmp(void)
{
#ifdef _OPENMP
    return 1;
#else
    return 0;
#endif
}
