/* Generic core of a coordsim co-simulation FMU: one sampled block, ticked at t0 + k*Ts.
 *
 * Written once; parametrised by the generated header "csfmu_model.h" (sizes, start values,
 * names, tunability) and by the CasADi-generated tick function
 *     csfmu_tick(z_aug, u, t, p) -> (z_aug_next, y)
 * where z_aug = [z; held outputs]. The FMI 2 and FMI 3 wrappers (fmi2_cs.c, fmi3_cs.c) map
 * their API onto the functions below.
 *
 * Semantics (the engine's): at each sample instant t_k = t0 + k*Ts the block computes
 * y_k = g(z_k, u(t_k)) and z_{k+1} = F(z_k, u(t_k)); y_k is held until t_{k+1}. Inputs set by
 * the master at a communication point are held over the following step. When the current
 * communication point is itself a sample instant not yet ticked, the outputs are evaluated
 * from the current inputs on request (so direct feedthrough is seen at the instant).
 * A step that is not a multiple of Ts is integrated exactly in that sense: every sample
 * instant inside it is taken, with the inputs held from the step's start.
 * CS_DIRECT (a stateless model): the outputs are evaluated at the current time from the
 * current inputs at every communication point; any step size. CS_GRID_ONLY (continuous
 * states integrated inside the tick with the fixed step Ts): a step that does not end on the
 * grid t0 + k*Ts is refused with a logged reason. A non-finite output or state is an error
 * (logged, naming the variable and the inputs), never a value returned with status OK.
 *
 * Elements (scalar real values) are indexed 0..CS_NELEM-1 in the order
 * outputs | inputs | states | parameters.
 */
#ifndef CSFMU_CORE_H
#define CSFMU_CORE_H

#include <stddef.h>
#include "csfmu_model.h"
#include "csfmu_tick.h"

#define CS_ALLOC(n) ((n) > 0 ? (n) : 1)

#define CS_Y0 0
#define CS_U0 (CS_NY)
#define CS_Z0 (CS_NY + CS_NU)
#define CS_P0 (CS_NY + CS_NU + CS_NZ)
#define CS_NELEM (CS_NY + CS_NU + CS_NZ + CS_NP)

/* status codes shared by FMI 2 and FMI 3 */
#define CS_OK 0
#define CS_WARNING 1
#define CS_ERROR 3

typedef enum {
    CS_MODE_INSTANTIATED = 1,
    CS_MODE_INIT = 2,
    CS_MODE_STEP = 3,
    CS_MODE_TERMINATED = 4,
    CS_MODE_ERROR = 5
} cs_mode;

/* Everything that makes up the FMU state (copied by get/set/serialize FMU state). */
typedef struct {
    double p[CS_ALLOC(CS_NP)];
    double u[CS_ALLOC(CS_NU)];
    double z[CS_ALLOC(CS_NAUG)];
    double t0;
    double time;
    double stop_time;
    long long k_next; /* index of the next sample instant not yet ticked */
    int stop_defined;
    int mode;
} cs_data;

typedef void (*cs_log_fn)(void *env, int status, const char *category, const char *message);

typedef struct {
    char magic[8];
    cs_data d;
    void *env;
    cs_log_fn log;
    int logging_on;
    const char *fmi; /* "fmi2" or "fmi3", prefixes function names in messages */
    /* CasADi work memory */
    const casadi_real *arg[CS_ALLOC(csfmu_tick_SZ_ARG)];
    casadi_real *res[CS_ALLOC(csfmu_tick_SZ_RES)];
    casadi_int iw[CS_ALLOC(csfmu_tick_SZ_IW)];
    casadi_real w[CS_ALLOC(csfmu_tick_SZ_W)];
    int mem;
    /* outputs evaluated at a pending sample instant (cache) */
    double y[CS_ALLOC(CS_NY)];
    double znext[CS_ALLOC(CS_NAUG)];
    int y_valid;
} cs_instance;

/* FMU state object = serialized form: checked header followed by the data. */
typedef struct {
    char magic[8];
    unsigned int version;
    unsigned int data_size;
    char guid[64];
    cs_data d;
} cs_state;

void cs_init(cs_instance *c, void *env, cs_log_fn log, int logging_on, const char *fmi);
void cs_release(cs_instance *c);
void cs_reset(cs_instance *c);
int cs_valid(const cs_instance *c);

int cs_fail(cs_instance *c, const char *fn, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
void cs_debug(cs_instance *c, const char *fn, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

int cs_require_mode(cs_instance *c, const char *fn, unsigned allowed_mask);
#define CS_M(m) (1u << (m))

int cs_setup_experiment(cs_instance *c, const char *fn, double start, int stop_defined, double stop);
int cs_enter_init(cs_instance *c, const char *fn);
int cs_exit_init(cs_instance *c, const char *fn);
int cs_terminate(cs_instance *c, const char *fn);

int cs_get_elements(cs_instance *c, const char *fn, const size_t idx[], size_t n, double out[]);
int cs_set_element(cs_instance *c, const char *fn, size_t idx, double value);
int cs_do_step(cs_instance *c, const char *fn, double t, double h);

void cs_state_fill(const cs_instance *c, cs_state *s);
int cs_state_check(cs_instance *c, const char *fn, const cs_state *s, size_t size);
void cs_state_apply(cs_instance *c, const cs_state *s);

#endif
