/*
 * SubmarinePlantNative: the model of subpilot.plant.SixDofPlant for the native runtime.
 *
 * The equations are not here: they are generated from the Python (submarine_plant_generated.h,
 * fmus/native/generate.py: the trim, the ship's constants, the mass matrix, Appendix A's
 * derivatives, the initial state and the outputs).  What is here is what is not an equation,
 * in the order of SixDofPlant: the constructor's checks beyond RANGES (the runtime checks
 * those), the trim mode, the mass matrix's inverse (the runtime's Gauss-Jordan where Python
 * has numpy.linalg.inv), the recovery inputs and the blow (SixDofPlant._recovery_inputs,
 * _hold, advance) and the state checks (SixDofPlant._check).
 *
 * The robustness draws (derivative_seed > 0): numpy.random.default_rng(seed).uniform as the
 * runtime's pcg64_seed and pcg64_uniform (bit for bit numpy's), one factor per hydrodynamic
 * derivative in the order the generated HYDRODYNAMIC_DERIVATIVES lists them.
 */
#include <math.h>
#include <string.h>

#include "config.h"
#include "model.h"
#include "numerics.h"
#include "submarine_plant_generated.h"

/* subpilot.plant.MAX_PITCH_DEG: beyond it the Euler-angle kinematics approach their singularity */
static const double MAX_PITCH_DEG = 85.0;
static const double DEG_PER_RAD = 180.0 / 3.141592653589793; /* subpilot.conversions.DEG_PER_RAD */
enum { U = 0, THETA = 7 };  /* subpilot.sixdof.U, THETA */
enum { TRIM_NEUTRAL = 0, TRIM_EXPLICIT = 1 };  /* subpilot.plant.TRIM_MODES */

typedef struct {
    Coefficients coef;
    ShipConstants ship;
    double u_c;                   /* the parameter's command speed, ft/s */
    double x[12];                 /* subpilot.sixdof.STATE_NAMES */
    double blown, blowable;       /* lb blown from the auxiliary tank so far, and its contents */
    double base_W_t, base_W_m;    /* the tanks' weight and moment before any blow */
    double operating_u_c, operating_blown;   /* what ship's u_c, W_t, W_m hold */
} PlantData;

const size_t MODEL_DATA_SIZE = sizeof(PlantData);

int model_initialize(double *v, void *data, double t0, char *why) {
    PlantData *d = data;
    (void)t0;
    const double seed = v[VR_derivative_seed];
    if (seed != floor(seed)) {
        say(why, "derivative_seed = %.17g: must be a whole number from 0 (nominal) to 4294967295", seed);
        return 0;
    }
    if (!(v[VR_derivative_spread] < 1.0)) {
        say(why, "derivative_spread = %.17g: must be a number >= 0 and < 1", v[VR_derivative_spread]);
        return 0;
    }
    if (!(fabs(v[VR_initial_pitch_deg]) < MAX_PITCH_DEG)) {
        say(why, "initial_pitch_deg=%.17g; allowed: |pitch| < %g", v[VR_initial_pitch_deg], MAX_PITCH_DEG);
        return 0;
    }
    d->coef = COEFFICIENTS_NOMINAL;
    if (seed != 0.0) {   /* subpilot.coefficients.perturbed_coefficients: each derivative times its factor */
        double bounds[2];
        factor_bounds(v[VR_derivative_spread], bounds);
        Pcg64 draws;
        pcg64_seed(&draws, (uint32_t)seed);
        for (int k = 0; k < N_HYDRODYNAMIC_DERIVATIVES; k++) {
            double *c = (double *)((char *)&d->coef + HYDRODYNAMIC_DERIVATIVES[k]);
            *c = *c * pcg64_uniform(&draws, bounds[0], bounds[1]);
        }
    }
    d->u_c = kn_to_fps(v[VR_command_speed_kn]);
    double base[3], tanks[3];
    if ((int)v[VR_trim_mode] == TRIM_NEUTRAL) {
        static const int given[3] = {VR_aux_tank_lb, VR_forward_tank_lb, VR_aft_tank_lb};
        for (int i = 0; i < 3; i++)
            if (v[given[i]] != 0.0) {
                say(why, "%s=%.17g; allowed: only with trim_mode='explicit' (trim_mode is 'neutral')",
                    VARIABLES[given[i]].name, v[given[i]]);
                return 0;
            }
        neutral_trim(&d->coef, d->u_c, base);
    } else {
        base[0] = v[VR_aux_tank_lb], base[1] = v[VR_forward_tank_lb], base[2] = v[VR_aft_tank_lb];
    }
    out_of_trim(base, v[VR_weight_error_lb], v[VR_forward_trim_lb], tanks);
    ship_constants(&d->coef, d->u_c, tanks, &d->ship);
    double M[6][6];
    mass_matrix(&d->coef, &d->ship, M);
    if (!invert(6, &M[0][0], &d->ship.mass_inverse[0][0])) {
        say(why, "the mass matrix of these coefficients is singular");
        return 0;
    }
    d->blowable = 0.0 > tanks[0] ? 0.0 : tanks[0];   /* Python's max(aux_lb, 0.0) */
    d->base_W_t = d->ship.W_t, d->base_W_m = d->ship.W_m;
    d->operating_u_c = d->u_c, d->operating_blown = 0.0;
    initial_state(d->u_c, v[VR_initial_pitch_deg], v[VR_initial_yaw_deg], v[VR_initial_depth_ft], d->x);
    d->blown = 0.0;
    return 1;
}

/* SixDofPlant._hold: the equations' constants for command speed u_c and blown_lb blown */
static void hold(PlantData *d, double u_c, double blown_lb) {
    if (u_c == d->operating_u_c && blown_lb == d->operating_blown) return;
    d->ship.u_c = u_c;
    d->ship.W_t = d->base_W_t - blown_lb;
    d->ship.W_m = d->base_W_m - d->coef.x_aux * blown_lb;
    d->operating_u_c = u_c, d->operating_blown = blown_lb;
}

typedef struct { const PlantData *d; double ds, db, dr; } Planes;

static void rhs(const void *ctx, const double *x, double *dx) {
    const Planes *p = ctx;
    derivatives(&p->d->coef, &p->d->ship, x, p->ds, p->db, p->dr, dx);
}

/* SixDofPlant._check */
static int check(double t, const double *x, char *why) {
    static const char *const names[12] = {"u_fps", "v_fps", "w_fps", "p_rad_s", "q_rad_s", "r_rad_s",
                                          "roll_rad", "pitch_rad", "yaw_rad", "x_ft", "y_ft", "depth_ft"};
    for (int i = 0; i < 12; i++)
        if (!isfinite(x[i])) { say(why, "SixDofPlant at t=%.6g s: state %s is %g", t, names[i], x[i]); return 0; }
    const double pitch_deg = x[THETA] * DEG_PER_RAD;
    if (!(fabs(pitch_deg) < MAX_PITCH_DEG)) {
        say(why, "SixDofPlant at t=%.6g s: state pitch_rad is %.6g rad (%.6g deg), |pitch| >= %g deg "
            "(Euler-angle singularity)", t, x[THETA], pitch_deg, MAX_PITCH_DEG);
        return 0;
    }
    if (!(x[U] > 0.0)) {
        say(why, "SixDofPlant at t=%.6g s: state u_fps is %.6g ft/s (forward speed <= 0: the model is for "
            "ahead motion)", t, x[U]);
        return 0;
    }
    return 1;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    PlantData *d = data;
    const int n = substeps(dt, v[VR_max_substep_s]);
    if (n == 0) return 1;
    /* SixDofPlant._recovery_inputs */
    double u_c = d->u_c, blow = 0.0;
    const double speed_kn = v[VR_speed_command_kn];
    if (!(speed_kn == v[VR_command_speed_kn] && v[VR_blow_lb_s] == 0.0)) {
        static const int inputs[2] = {VR_speed_command_kn, VR_blow_lb_s};
        for (int i = 0; i < 2; i++)
            if (!(v[inputs[i]] >= 0.0) || !isfinite(v[inputs[i]])) {
                say(why, "SixDofPlant at t=%.6g s: input %s = %.17g; allowed: a finite value >= 0", t,
                    VARIABLES[inputs[i]].name, v[inputs[i]]);
                return 0;
            }
        u_c = kn_to_fps(speed_kn), blow = v[VR_blow_lb_s];
    }
    double blown = d->blown;
    if (blow != 0.0 || blown != 0.0) {
        const double cap = d->blowable, mid = blown + 0.5 * blow * dt, end = blown + blow * dt;
        hold(d, u_c, cap < mid ? cap : mid);
        blown = cap < end ? cap : end;
    } else {
        hold(d, u_c, 0.0);
    }
    double x[12];
    memcpy(x, d->x, sizeof x);
    const Planes planes = {d, v[VR_stern_plane_deg] * RAD_PER_DEG, v[VR_bow_plane_deg] * RAD_PER_DEG,
                           v[VR_rudder_deg] * RAD_PER_DEG};
    rk4_advance(rhs, &planes, 12, x, n, dt / n);
    if (!check(t + dt, x, why)) return 0;
    memcpy(d->x, x, sizeof x);
    d->blown = blown;
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    const PlantData *d = data;
    (void)t, (void)why;
    plant_outputs(d->x, &v[FIRST_OUTPUT_VR]);
    return 1;
}
