/* Embed the generated WE-Rofi model in a C program: gcc and libm, nothing else.
 *
 *   gcc -O2 -c generated/werofi.c -o werofi.o
 *   gcc -O2 -std=c99 -Wall -Wextra -Igenerated examples/swim10.c generated/werofi_api.c werofi.o -lm -o swim10
 *   ./swim10
 *
 * A 10 s swim (3000 RK4 steps of 1/300 s) from rest at the origin, with the default
 * parameters (the paper's Table III) at 2 Hz and 8.5 cm. Prints the final state and the
 * marker's mean speed over the last second. Only the C API of werofi_api.h is used: the
 * parameters are set by name, so their order in the parameter vector never matters here.
 */
#include <math.h>
#include <stdio.h>
#include "werofi_api.h"

#define STEPS 3000

int main(void) {
    werofi_model *m = werofi_model_new();
    if (!m) {
        fprintf(stderr, "out of memory\n");
        return 1;
    }
    int status = werofi_set_gait(m, 2.0, 0.085, 0.0);
    if (status == WEROFI_OK) status = werofi_reset(m, 0.0, 0.0, 0.0); /* at rest after the new gait */
    double sum = 0.0;
    for (int k = 0; k < STEPS && status == WEROFI_OK; ++k) {
        status = werofi_step(m, 1.0 / 300.0);
        if (status == WEROFI_OK && k >= STEPS - 300) {
            double vel[2];
            status = werofi_marker(m, NULL, vel);
            sum += sqrt(vel[0] * vel[0] + vel[1] * vel[1]);
        }
    }
    if (status != WEROFI_OK) {
        fprintf(stderr, "swim10: %s\n", werofi_strerror(status));
        werofi_free(m);
        return 1;
    }
    double x[WEROFI_N_STATES];
    werofi_get_state(m, x);
    printf("final_state");
    for (int i = 0; i < WEROFI_N_STATES; ++i) printf(" %.17g", x[i]);
    printf("\nmean_speed_last_second %.17g\n", sum / 300);
    werofi_free(m);
    return 0;
}
