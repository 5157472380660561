/* Law (24)/(25) of the paper, the first-order PBVC, as a C controller of the stack.
 *
 *   V = q̇_d + δ̂₁ − K e,   dδ̂₁/dt = −Γ⁻¹ e,   e = q − q_d
 *
 * The same arithmetic in the same order as `laws/src/pbvc1.rs`, so a run with this law
 * on a joint gives the Rust law's trace, and it exports the same state (δ̂₁, the last
 * output): a swap between the two imports it, bit for bit. Its name is the built-in
 * `pbvc1`, so its gains are the run configuration's (`joints[j].gains.pbvc1`).
 *
 *   cargo build --release -p edrm-c
 *   cc -O2 -Icsdk/include examples/c/pbvc1.c target/release/libedrm.a -lpthread -ldl -lm -o pbvc1-c
 *   supervisor swap --run-id RUN --joint 0 --exec ./pbvc1-c
 */
#include <math.h>
#include <stdlib.h>

#include "edrm.h"

typedef struct {
    double k;           /* K [V/rad] */
    double gamma;       /* Γ [rad·s/V] */
    double dt_s;        /* the control period [s] */
    const char *scenario;
    double delta_hat_v; /* δ̂₁ [V] */
    double last_v;      /* the previous output [V] */
} pbvc1;

static void *create(const edrm_setup *s) {
    pbvc1 *p = malloc(sizeof *p);
    if (p == NULL || s->n_gains != 2) {
        free(p);
        return NULL;
    }
    p->k = s->gains[0];
    p->gamma = s->gains[1];
    p->dt_s = s->period_s;
    p->scenario = s->scenario; /* lives as long as the process */
    p->delta_hat_v = 0.0;
    p->last_v = NAN;
    return p;
}

static double step(void *law, const edrm_input *x) {
    pbvc1 *p = law;
    double q_d, qd_d;
    edrm_reference(p->scenario, x->t_s, &q_d, &qd_d, NULL);
    double e = x->q_rad - q_d;
    double v = qd_d + p->delta_hat_v - p->k * e; /* (24) */
    double d = -p->dt_s * e / p->gamma;          /* (25), forward Euler */
    /* Anti-windup: no update that drives a clamped output further into the limit. */
    int blocked = (x->applied_v < p->last_v && d > 0.0) || (x->applied_v > p->last_v && d < 0.0);
    if (!blocked) {
        p->delta_hat_v += d;
    }
    p->last_v = v;
    return v;
}

static void export_state(const void *law, double out[4]) {
    const pbvc1 *p = law;
    out[0] = p->delta_hat_v;
    out[1] = p->last_v;
    out[2] = 0.0;
    out[3] = 0.0;
}

static int import_state(void *law, const double in[4]) {
    pbvc1 *p = law;
    p->delta_hat_v = in[0];
    p->last_v = in[1];
    return 0;
}

static void shift_estimate(void *law, double dv_v) {
    pbvc1 *p = law;
    p->delta_hat_v += dv_v;
    p->last_v += dv_v;
}

static void destroy(void *law) { free(law); }

static const edrm_gain GAINS[] = {
    {"k", "V/rad", 150.0, 0.0, 1e6},
    {"gamma", "rad·s/V", 0.0013, 1e-12, 1e6},
};

static const edrm_law LAW = {
    .name = "pbvc1",
    .equation = "(24) V = q̇_d + δ̂₁ − K e, (25) dδ̂₁/dt = −Γ⁻¹ e",
    .gains = GAINS,
    .n_gains = 2,
    .create = create,
    .step = step,
    .export_state = export_state,
    .import_state = import_state,
    .shift_estimate = shift_estimate,
    .destroy = destroy,
};

int main(void) { return edrm_run(&LAW); }
