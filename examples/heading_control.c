/* A heading controller on the generated C API: once per tail beat it sets the CPG bias
 * so that the fish turns toward a waypoint, until the marker is within 10 cm of it.
 *
 *   gcc -O2 -c generated/werofi.c -o werofi.o
 *   gcc -O2 -std=c99 -Wall -Wextra -Werror -Igenerated examples/heading_control.c \
 *       generated/werofi_api.c werofi.o -lm -o heading_control
 *   ./heading_control            # waypoint (-3, -1) m
 *   ./heading_control X Y        # another waypoint [m]
 *
 * The fish starts at rest at the origin, heading 0 (it swims toward -x), at 2 Hz and
 * 8.5 cm. The course is the direction the marker moved over the last tail beat (the
 * head yaws within a beat, so the course over a whole beat is what the bias changes);
 * the bias is proportional to the bearing error, within +-0.4 rad (the paper turns at
 * 0.47 rad). A positive bias turns the fish clockwise, so a waypoint to the left of the
 * course gets a negative bias. At the largest bias the fish turns on a circle of about
 * 2 m radius: a waypoint inside it is circled, not reached.
 *
 * Prints one line per tail beat, "beat K step N bias B x X y Y" (the bias set for the beat
 * that starts at RK4 step N, and the marker there), then "reached step N x X y Y" and
 * exit code 0, or "missed ..." and 1 after 60 s.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "werofi_api.h"

#define FREQUENCY 2.0          /* Hz */
#define AMPLITUDE 0.085        /* m */
#define STEPS_PER_BEAT 150     /* RK4 steps of 1/300 s in one tail beat at 2 Hz */
#define GAIN 0.6               /* rad of bias per rad of bearing error */
#define BIAS_MAX 0.4           /* rad */
#define REACHED 0.1            /* m */
#define MAX_BEATS 120          /* 60 s */

static double wrap(double a) { return atan2(sin(a), cos(a)); }

static double clamp(double v, double lo, double hi) { return v < lo ? lo : v > hi ? hi : v; }

static int fail(werofi_model *m, int status) {
    fprintf(stderr, "heading_control: %s\n", werofi_strerror(status));
    werofi_free(m);
    return 1;
}

int main(int argc, char **argv) {
    double goal[2] = {-3.0, -1.0};
    if (argc == 3) {
        char *end0, *end1;
        goal[0] = strtod(argv[1], &end0);
        goal[1] = strtod(argv[2], &end1);
        if (*end0 || *end1) {
            fprintf(stderr, "usage: heading_control [X Y]  (the waypoint in metres)\n");
            return 2;
        }
    } else if (argc != 1) {
        fprintf(stderr, "usage: heading_control [X Y]  (the waypoint in metres)\n");
        return 2;
    }
    werofi_model *m = werofi_model_new();
    if (!m) {
        fprintf(stderr, "heading_control: out of memory\n");
        return 1;
    }
    int status = werofi_set_gait(m, FREQUENCY, AMPLITUDE, 0.0);
    if (status == WEROFI_OK) status = werofi_reset(m, 0.0, 0.0, 0.0);
    if (status != WEROFI_OK) return fail(m, status);

    double x[WEROFI_N_STATES], pos[2], last[2];
    werofi_get_state(m, x);
    double course = wrap(x[2] + 3.14159265358979323846); /* at rest: the way the head points */
    status = werofi_marker(m, last, NULL);
    if (status != WEROFI_OK) return fail(m, status);
    long step = 0;
    for (int beat = 0; beat < MAX_BEATS; ++beat) {
        werofi_marker(m, pos, NULL);
        if (beat > 0) course = atan2(pos[1] - last[1], pos[0] - last[0]);
        last[0] = pos[0];
        last[1] = pos[1];
        const double bearing = atan2(goal[1] - pos[1], goal[0] - pos[0]);
        const double bias = clamp(-GAIN * wrap(bearing - course), -BIAS_MAX, BIAS_MAX);
        status = werofi_set_gait(m, FREQUENCY, AMPLITUDE, bias);
        if (status != WEROFI_OK) return fail(m, status);
        printf("beat %d step %ld bias %.17g x %.17g y %.17g\n", beat, step, bias, pos[0], pos[1]);
        for (int k = 0; k < STEPS_PER_BEAT; ++k) {
            status = werofi_step(m, 1.0 / 300.0);
            if (status == WEROFI_OK) status = werofi_marker(m, pos, NULL);
            if (status != WEROFI_OK) return fail(m, status);
            ++step;
            if (hypot(goal[0] - pos[0], goal[1] - pos[1]) < REACHED) {
                printf("reached step %ld x %.17g y %.17g\n", step, pos[0], pos[1]);
                werofi_free(m);
                return 0;
            }
        }
    }
    printf("missed step %ld x %.17g y %.17g\n", step, pos[0], pos[1]);
    werofi_free(m);
    return 1;
}
