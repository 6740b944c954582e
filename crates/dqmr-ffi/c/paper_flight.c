/* The paper's experiment flown through dqmr's C ABI: for each controller named on the command
 * line, the controller (dqmr_controller_*) closes the loop around the native plant
 * (dqmr_sim_*), and each step's rotor commands are checked against the flight the Rust core
 * flies on its own (dqmr_fly). Then the errors a caller can meet. `make test` builds and runs it:
 *
 *   paper_flight SCENARIO.toml CONTROLLER[=METRES]...
 *
 * METRES is how far apart the closed-loop flights may come (default SAME_FLIGHT).
 *
 * It prints one line per check and closes with "N passed, N failed"; the exit code is the
 * number of failures. */

/* clock_gettime and CLOCK_MONOTONIC are POSIX. */
#define _POSIX_C_SOURCE 200809L

#include "dqmr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* Rotor speeds are about 10^3 rad/s. The C API hands the controller the state as position and
 * quaternion, which the Rust loop keeps as a dual quaternion: the commands agree to rounding. */
#define TOLERANCE 1e-6
/* In closed loop the flights are the same flight if no position is a micrometre apart. A
 * controller that chatters at the rotor limits (the paper's recovery term after the hold) grows
 * the rounding a billionfold there before it settles: its command line gives it more room. */
#define SAME_FLIGHT 1e-6

static int passed = 0, failed = 0;

static void check(int ok, const char *what, const char *detail) {
    printf("%s %s%s%s\n", ok ? "ok    " : "FAILED", what, detail[0] ? ": " : "", detail);
    if (ok) {
        passed++;
    } else {
        failed++;
    }
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    rewind(f);
    char *text = malloc((size_t)size + 1);
    if (text && fread(text, 1, (size_t)size, f) != (size_t)size) {
        free(text);
        text = NULL;
    }
    fclose(f);
    if (text) {
        text[size] = '\0';
    }
    return text;
}

static double seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The largest |a[i] - b[i]| over n entries, NaN counted as infinite. */
static double gap(const double *a, const double *b, size_t n) {
    double worst = 0.0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs(a[i] - b[i]);
        worst = d <= worst ? worst : (isnan(d) ? INFINITY : d);
    }
    return worst;
}

/* `name` through the C API against the flight the Rust core flies on its own: fed the Rust
 * flight's states one by one, the controller must give the Rust flight's commands; closing the
 * loop around the C API's plant, it must fly the same flight. */
static void fly(const char *scenario, const char *name, double same_flight) {
    char what[128], detail[512];
    DqmrController *replayed = NULL, *flown = NULL;
    DqmrSim *sim = NULL;
    /* --8<-- [start:create] */
    if (dqmr_controller_new(scenario, name, &replayed) != DQMR_STATUS_OK || dqmr_controller_new(scenario, name, &flown) != DQMR_STATUS_OK ||
        dqmr_sim_new(scenario, &sim) != DQMR_STATUS_OK) {
        check(0, name, dqmr_last_error());
        dqmr_controller_free(replayed);
        dqmr_controller_free(flown);
        return;
    }
    size_t n = dqmr_controller_rotor_count(flown), steps = dqmr_sim_length(sim), rows = 0;
    /* --8<-- [end:create] */
    double dt = dqmr_sim_control_period(sim);
    DqmrState *states = malloc(steps * sizeof(DqmrState));
    double *commands = malloc(steps * n * sizeof(double));
    DqmrStatus rust = dqmr_fly(scenario, name, states, commands, steps, &rows);
    snprintf(what, sizeof what, "%s flown in Rust", name);
    check(rust == DQMR_STATUS_OK && rows == steps, what, rust == DQMR_STATUS_OK ? "" : dqmr_last_error());

    DqmrCommand command;
    double replay_gap = 0.0, busy = 0.0;
    size_t k = 0;
    for (; k < rows; k++) {
        double start = seconds();
        if (dqmr_controller_command(replayed, (double)k * dt, &states[k], &command) != DQMR_STATUS_OK) {
            break;
        }
        busy += seconds() - start;
        replay_gap = fmax(replay_gap, gap(command.rotor_speeds, &commands[k * n], n));
    }
    snprintf(what, sizeof what, "%s step for step", name);
    snprintf(detail, sizeof detail, "%zu steps, commands at most %.2g rad/s from Rust's, %.2f us a step%s%s", k, replay_gap, 1e6 * busy / (double)(k ? k : 1),
             k < rows ? "; " : "", k < rows ? dqmr_last_error() : "");
    check(k == rows && replay_gap <= TOLERANCE, what, detail);

    double command_gap = 0.0, position_gap = 0.0;
    DqmrState estimate, truth;
    DqmrStatus status = DQMR_STATUS_OK;
    /* --8<-- [start:closed-loop] */
    for (k = 0; k < rows && status == DQMR_STATUS_OK; k++) {
        dqmr_sim_state(sim, &truth);
        position_gap = fmax(position_gap, gap(truth.position, states[k].position, 3));
        dqmr_sim_estimate(sim, &estimate);
        status = dqmr_controller_command(flown, dqmr_sim_time(sim), &estimate, &command);
        if (status == DQMR_STATUS_OK) {
            command_gap = fmax(command_gap, gap(command.rotor_speeds, &commands[k * n], n));
            status = dqmr_sim_step(sim, command.rotor_speeds, n);
        }
    }
    /* --8<-- [end:closed-loop] */
    snprintf(what, sizeof what, "%s in closed loop", name);
    snprintf(detail, sizeof detail, "%zu steps, positions at most %.2g m (allowed %.2g) and commands at most %.2g rad/s from Rust's%s%s", k, position_gap, same_flight, command_gap,
             status == DQMR_STATUS_OK ? "" : "; ", status == DQMR_STATUS_OK ? "" : dqmr_last_error());
    check(k == rows && status == DQMR_STATUS_OK && position_gap <= same_flight, what, detail);

    free(states);
    free(commands);
    dqmr_sim_free(sim);
    dqmr_controller_free(replayed);
    dqmr_controller_free(flown);
}

/* What a caller meets when it gets something wrong: a status and a message naming it. */
static void errors(const char *scenario) {
    char detail[512];
    DqmrController *c = NULL;

    DqmrStatus s = dqmr_controller_new("duration = \"long\"", "tracking", &c);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_INVALID_SCENARIO && c == NULL && strstr(dqmr_last_error(), "duration"), "a bad scenario is refused, naming the field", detail);

    s = dqmr_controller_new(scenario, "lqr", &c);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_INVALID_SCENARIO && strstr(dqmr_last_error(), "lqr"), "an unknown controller is refused, naming it", detail);

    s = dqmr_controller_new("base = \"paper\"\nduration = 20.0\n", "tracking", &c);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_INVALID_SCENARIO && strstr(dqmr_last_error(), "resolved_toml"), "a scenario that inherits is refused, saying how to resolve it", detail);

    s = dqmr_controller_new(NULL, "tracking", &c);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_NULL_ARGUMENT && strstr(dqmr_last_error(), "scenario_toml"), "a null argument is refused, naming it", detail);

    if (dqmr_controller_new(scenario, "tracking", &c) != DQMR_STATUS_OK) {
        check(0, "the tracking controller", dqmr_last_error());
        return;
    }
    DqmrState x = {{1.0, 0.0, 0.0}, {0.5, 0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}};
    DqmrCommand cmd;
    s = dqmr_controller_command(c, 0.0, &x, &cmd);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_INVALID_ARGUMENT && strstr(dqmr_last_error(), "state.attitude"), "a non-unit attitude is refused", detail);

    x.attitude[0] = 1.0;
    dqmr_controller_command(c, 1.0, &x, &cmd);
    s = dqmr_controller_command(c, 0.5, &x, &cmd);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_INVALID_ARGUMENT && strstr(dqmr_last_error(), "previous call's 1 s"), "a time before the previous call's is refused", detail);

    x.velocity[1] = NAN;
    s = dqmr_controller_command(c, 0.0, &x, &cmd);
    snprintf(detail, sizeof detail, "status %d, \"%s\"", (int)s, dqmr_last_error());
    check(s == DQMR_STATUS_INVALID_ARGUMENT && strstr(dqmr_last_error(), "state.velocity[1]"), "a NaN in the state is refused, naming the entry", detail);

    /* PX4 level with the nose east: dqmr's ENU has east along x, so the body x axis is world x
     * and the attitude is the identity (up to sign). */
    DqmrPx4State px4 = {{2.0, 1.0, -3.0}, {sqrt(0.5), 0.0, 0.0, sqrt(0.5)}, {0.0, 1.0, 0.0}, {0.1, 0.2, 0.3}};
    s = dqmr_state_from_px4(&px4, &x);
    snprintf(detail, sizeof detail, "position (%.3g, %.3g, %.3g), attitude (%.3g, %.3g, %.3g, %.3g), velocity (%.3g, %.3g, %.3g), rate (%.3g, %.3g, %.3g)", x.position[0],
             x.position[1], x.position[2], x.attitude[0], x.attitude[1], x.attitude[2], x.attitude[3], x.velocity[0], x.velocity[1], x.velocity[2],
             x.angular_velocity[0], x.angular_velocity[1], x.angular_velocity[2]);
    int identity = fabs(fabs(x.attitude[0]) - 1.0) < 1e-12;
    int moved = fabs(x.position[0] - 1.0) < 1e-12 && fabs(x.position[1] - 2.0) < 1e-12 && fabs(x.position[2] - 3.0) < 1e-12;
    int forward = fabs(x.velocity[0] - 1.0) < 1e-12 && fabs(x.velocity[1]) < 1e-12 && fabs(x.velocity[2]) < 1e-12;
    int rate = fabs(x.angular_velocity[0] - 0.1) < 1e-12 && fabs(x.angular_velocity[1] + 0.2) < 1e-12 && fabs(x.angular_velocity[2] + 0.3) < 1e-12;
    check(s == DQMR_STATUS_OK && identity && moved && forward && rate, "PX4's NED/FRD estimate in dqmr's ENU/FLU", detail);
    dqmr_controller_free(c);
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s SCENARIO.toml CONTROLLER[=METRES]...\n", argv[0]);
        return 2;
    }
    char *scenario = read_file(argv[1]);
    if (!scenario) {
        fprintf(stderr, "%s: cannot read the scenario\n", argv[1]);
        return 2;
    }
    printf("dqmr %s through its C ABI, %s\n", dqmr_version(), argv[1]);
    for (int i = 2; i < argc; i++) {
        char *room = strchr(argv[i], '=');
        double same_flight = SAME_FLIGHT;
        if (room) {
            *room = '\0';
            same_flight = strtod(room + 1, NULL);
        }
        fly(scenario, argv[i], same_flight);
    }
    errors(scenario);
    free(scenario);
    printf("%d passed, %d failed\n", passed, failed);
    return failed;
}
