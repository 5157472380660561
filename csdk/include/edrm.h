/* The C SDK of the edrm stack: a controller process around a law written in C or C++.
 *
 * A law is one `step` function and a state of up to four numbers; `edrm_run` does the
 * rest, as the Rust SDK (`controller::sdk::run`) does for a Rust law: the command line
 * the supervisor starts controllers with (`--describe`, `--config --joint --law
 * --instance-id --shadow --gains`, `--spare`), the key, tagged commands, the roster,
 * shadow following (state import for the same law, back-calculation through
 * `shift_estimate` otherwise), warm spares, a clean stop, the counters and the closing
 * line. Link with the static library `libedrm.a` (`cargo build --release -p edrm-c`):
 *
 *   cc -O2 -Icsdk/include law.c target/release/libedrm.a -lpthread -ldl -lm -o law
 *
 * Every function pointer is called from one thread; `step` runs in the loop (allocate
 * nothing there). `examples/c/pbvc1.c` is the paper's law (24) in C. */
#ifndef EDRM_H
#define EDRM_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* What a law sees each period (`laws::JointInput`). */
typedef struct {
    double t_s;       /* time of the sample [s] */
    double q_rad;     /* joint position q [rad] */
    double qd_rad_s;  /* joint velocity q̇ [rad/s] */
    double applied_v; /* the voltage the plant applied over the previous period [V] */
} edrm_input;

/* One gain: its name (as `--gains` and the stack file spell it), unit, default, range. */
typedef struct {
    const char *name;
    const char *unit;
    double default_value;
    double min;
    double max;
} edrm_gain;

/* What a law is built from: the joint, the control period, the run's scenario
 * ("tracking" or "regulation"), and the gains in the order the law describes them
 * (the defaults, the run configuration's for this law, `--gains` over those). */
typedef struct {
    size_t joint;
    double period_s;
    const char *scenario;
    const double *gains;
    size_t n_gains;
} edrm_setup;

/* A law: its name (`a-z 0-9 - _`, up to 32, starting with a letter; a built-in law's
 * name, e.g. "pbvc1", takes that law's gains and state), a one-line equation, its
 * gains, and what to call. `create` returns the law's state (NULL: it cannot be built
 * with this setup); `export_state` writes four numbers, `import_state` takes them
 * (0 on success); `shift_estimate` moves the law's output by `dv_v` at any input. */
typedef struct {
    const char *name;
    const char *equation;
    const edrm_gain *gains;
    size_t n_gains;
    void *(*create)(const edrm_setup *setup);
    double (*step)(void *law, const edrm_input *x);
    void (*export_state)(const void *law, double out[4]);
    int (*import_state)(void *law, const double in[4]);
    void (*shift_estimate)(void *law, double dv_v);
    void (*destroy)(void *law);
} edrm_law;

/* Runs the controller process for `law` with the process's command line; returns the
 * exit status (`return edrm_run(&law);` from `main`): 0 after the run's end, 2 on an
 * error (said on stderr), 3 when stopped before the end. */
int edrm_run(const edrm_law *law);

/* The paper's reference of `scenario` at `t_s` (`laws::trajectory::reference`, the same
 * bits): q_d [rad], q̇_d [rad/s], q̈_d [rad/s²] (any pointer may be NULL). 0, or -1 for
 * an unknown scenario. */
int edrm_reference(const char *scenario, double t_s, double *q_rad, double *qd_rad_s,
                   double *qdd_rad_s2);

#ifdef __cplusplus
}
#endif

#endif
