/* Timing of the native controller FMU in a C host (benchmarks/native.py compiles and runs it).
 *
 * usage: native_step BINARY GUID DELAY_VR PREVIEW_VR INPUT_VR0 INPUT_VR1 INPUT_VR2 COMMAND_VR N ROWS COLS
 * Prints, in seconds:
 *   init T         fmi2ExitInitializationMode at controller.delay = 0.3 s, controller.preview = 1.0 s
 *   step T         best of 7 blocks of 10,000 steps, per step: set 3 inputs, fmi2DoStep, get the command
 *   bare T         the same blocks of a bare loop: y = W z with W of ROWS x COLS (the controller's W),
 *                  four rows at a time as the core's sp_gemv, z swapped with y each step, as the
 *                  controller's one-matrix step does
 *   worst T        the slowest single step of N steps (clock_gettime around each)
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)category;
    fprintf(stderr, "%s %d %s\n", name, (int)status, message);
}

#define BLOCK 10000
#define BLOCKS 7

int main(int argc, char **argv)
{
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2Component c;
    fmi2ValueReference delay_vr, preview_vr, inputs[3], command_vr;
    long n, rows, cols, k, b, i, j;
    double t0, init, best_step = 1e30, best_bare = 1e30, worst = 0.0, sink = 0.0;
    double *W, *z, *y, *input_rows;
    const fmi2Real delay = 0.3, preview = 1.0;
    if (argc != 12) {
        fprintf(stderr, "usage: see the comment at the top\n");
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 3;
    }
    *(void **)&instantiate = dlsym(lib, "fmi2Instantiate");
    *(void **)&setup = dlsym(lib, "fmi2SetupExperiment");
    *(void **)&enter = dlsym(lib, "fmi2EnterInitializationMode");
    *(void **)&exit_init = dlsym(lib, "fmi2ExitInitializationMode");
    *(void **)&set_real = dlsym(lib, "fmi2SetReal");
    *(void **)&get_real = dlsym(lib, "fmi2GetReal");
    *(void **)&do_step = dlsym(lib, "fmi2DoStep");
    *(void **)&free_instance = dlsym(lib, "fmi2FreeInstance");
    delay_vr = (fmi2ValueReference)atol(argv[3]);
    preview_vr = (fmi2ValueReference)atol(argv[4]);
    for (i = 0; i < 3; ++i) {
        inputs[i] = (fmi2ValueReference)atol(argv[5 + i]);
    }
    command_vr = (fmi2ValueReference)atol(argv[8]);
    n = atol(argv[9]);
    rows = atol(argv[10]);
    cols = atol(argv[11]);

    c = instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        return 4;
    }
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c);
    set_real(c, &delay_vr, 1, &delay);
    set_real(c, &preview_vr, 1, &preview);
    t0 = now();
    if (exit_init(c) != fmi2OK) {
        return 5;
    }
    init = now() - t0;

    input_rows = malloc(sizeof(double) * 3 * BLOCK);
    srand(1);
    for (i = 0; i < 3 * BLOCK; ++i) {
        input_rows[i] = ((double)rand() / RAND_MAX - 0.5) * (i % 3 == 0 ? 0.02 : (i % 3 == 1 ? 2.0 : 0.6));
    }
    W = malloc(sizeof(double) * (size_t)(rows * cols));
    z = calloc((size_t)cols, sizeof(double));
    y = calloc((size_t)cols, sizeof(double));
    for (i = 0; i < rows * cols; ++i) {
        W[i] = ((double)rand() / RAND_MAX - 0.5) * 0.01;
    }
    for (b = 0; b < BLOCKS; ++b) {
        double start = now(), elapsed;
        for (k = 0; k < BLOCK; ++k) {
            fmi2Real u;
            set_real(c, inputs, 3, input_rows + 3 * k);
            do_step(c, (double)(b * BLOCK + k) * 0.01, 0.01, fmi2True);
            get_real(c, &command_vr, 1, &u);
            sink += u;
        }
        elapsed = (now() - start) / BLOCK;
        best_step = elapsed < best_step ? elapsed : best_step;

        start = now();
        for (k = 0; k < BLOCK; ++k) {
            double *swap;
            for (j = 0; j < 3; ++j) {
                z[rows - 1 + j] = input_rows[3 * k + j];
            }
            /* Four rows at a time, each sum in column order: the plain-C kernel the core uses too. */
            for (i = 0; i + 4 <= rows; i += 4) {
                const double *r0 = W + i * cols, *r1 = r0 + cols, *r2 = r1 + cols, *r3 = r2 + cols;
                double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
                for (j = 0; j < cols; ++j) {
                    s0 += r0[j] * z[j];
                    s1 += r1[j] * z[j];
                    s2 += r2[j] * z[j];
                    s3 += r3[j] * z[j];
                }
                y[i] = s0;
                y[i + 1] = s1;
                y[i + 2] = s2;
                y[i + 3] = s3;
            }
            for (; i < rows; ++i) {
                double s = 0.0;
                for (j = 0; j < cols; ++j) {
                    s += W[i * cols + j] * z[j];
                }
                y[i] = s;
            }
            sink += y[rows - 1];
            swap = z;
            z = y;
            y = swap;
        }
        elapsed = (now() - start) / BLOCK;
        best_bare = elapsed < best_bare ? elapsed : best_bare;
    }
    for (k = 0; k < n; ++k) {
        const double *row = input_rows + 3 * (k % BLOCK);
        double start = now(), elapsed;
        set_real(c, inputs, 3, row);
        do_step(c, (double)(BLOCKS * BLOCK + k) * 0.01, 0.01, fmi2True);
        elapsed = now() - start;
        worst = elapsed > worst ? elapsed : worst;
    }
    free_instance(c);
    printf("init %.9g\nstep %.9g\nbare %.9g\nworst %.9g\nsink %g\n", init, best_step, best_bare, worst, sink);
    free(W);
    free(z);
    free(y);
    free(input_rows);
    return 0;
}
