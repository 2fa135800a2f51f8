/* Timing of the native controller FMU in a C host (benchmarks/native.py compiles and runs it).
 *
 * usage: native_step BINARY GUID TS_VR DELAY_VR PREVIEW_VR INPUT_VR0 INPUT_VR1 INPUT_VR2 COMMAND_VR N
 *                    SAMPLE_TIME DELAY PREVIEW L NP INITS
 * (controller.sample_time, .delay, .preview in s; L and NP the delay and preview in samples)
 * Prints, in seconds:
 *   init T         fmi2ExitInitializationMode at those settings (the whole design), best of INITS
 *                  instances (each instantiated, initialized and freed but the last)
 *   step T         best of 35 blocks of 2,000 steps, per step: set 3 inputs, fmi2DoStep, get the command
 *   bare T         the same blocks of a bare loop: y = W z with W of (n + 1) x (n + 3) (the dense
 *                  step's W, n = 4 + L + NP + 1), four rows at a time as the core's sp_gemv, z swapped
 *                  with y each step, as the dense one-matrix step does
 *   rings T        the same blocks of a bare loop of the structured step's operations: the car's
 *                  4 x 4 update with the innovation of 3 channels through 5 gain rows, one value
 *                  written into each of two mirrored rings (L and NP + 1 long) whose heads move, and
 *                  the next command as the dot product of the gain over the 4 states and both windows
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

#define BLOCK 2000
#define BLOCKS 35

/* The structured step's operations on random data (sp_controller.c's structured_step, bare). */
typedef struct rings {
    long l, p;
    double F[16], G[4], H[4], ca[4], K[5 * 3], Kx[4], *Ku, *Kw, x[4], *c, *w, u;
    long ch, wh;
} rings;

static double rings_step(rings *r, const double *y)
{
    const double *c = r->c + r->ch, *w = r->w + r->wh;
    const double applied = r->l ? c[0] : r->u;
    double e[3], xn[4], newest, command;
    long i, j;
    e[0] = y[0] - r->x[0];
    e[1] = y[1] - (r->ca[0] * r->x[0] + r->ca[1] * r->x[1] + r->ca[2] * r->x[2] + r->ca[3] * r->x[3] +
                   applied * 0.004);
    e[2] = y[2] - w[r->p - 1];
    for (i = 0; i < 4; ++i) {
        xn[i] = r->F[i * 4] * r->x[0] + r->F[i * 4 + 1] * r->x[1] + r->F[i * 4 + 2] * r->x[2] +
                r->F[i * 4 + 3] * r->x[3] + applied * r->G[i] + w[0] * r->H[i] +
                r->K[i * 3] * e[0] + r->K[i * 3 + 1] * e[1] + r->K[i * 3 + 2] * e[2];
    }
    newest = w[r->p - 1] + r->K[12] * e[0] + r->K[13] * e[1] + r->K[14] * e[2];
    command = r->Kx[0] * xn[0] + r->Kx[1] * xn[1] + r->Kx[2] * xn[2] + r->Kx[3] * xn[3];
    if (r->l) {
        double sum = 0.0;
        for (j = 0; j + 1 < r->l; ++j) {
            sum += r->Ku[j] * c[j + 1];
        }
        command += sum + r->Ku[r->l - 1] * r->u;
    }
    if (r->p >= 2) {
        double sum = 0.0;
        for (j = 0; j + 2 < r->p; ++j) {
            sum += r->Kw[j] * w[j + 1];
        }
        command += sum + r->Kw[r->p - 2] * newest;
    }
    command = -command;
    memcpy(r->x, xn, sizeof xn);
    if (r->l) {
        r->c[r->ch] = r->u;
        r->c[r->ch + r->l] = r->u;
        r->ch = r->ch + 1 == r->l ? 0 : r->ch + 1;
    }
    {
        const long head = r->wh, at = head == 0 ? r->p - 1 : head - 1;
        r->w[head] = 0.0;
        r->w[head + r->p] = 0.0;
        r->wh = head + 1 == r->p ? 0 : head + 1;
        if (r->p >= 2) {
            r->w[at] = newest;
            r->w[at + r->p] = newest;
        }
    }
    r->u = command;
    return command;
}

static double uniform(double scale)
{
    return ((double)rand() / RAND_MAX - 0.5) * scale;
}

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
    fmi2Component c = NULL;
    fmi2ValueReference ts_vr, delay_vr, preview_vr, inputs[3], command_vr;
    long n, rows, cols, k, b, i, j;
    double t0, init, best_step = 1e30, best_bare = 1e30, best_rings = 1e30, worst = 0.0, sink = 0.0;
    double *W, *z, *y, *input_rows;
    fmi2Real ts, delay, preview;
    rings r;
    long init_repeat;
    if (argc != 17) {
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
    ts_vr = (fmi2ValueReference)atol(argv[3]);
    delay_vr = (fmi2ValueReference)atol(argv[4]);
    preview_vr = (fmi2ValueReference)atol(argv[5]);
    for (i = 0; i < 3; ++i) {
        inputs[i] = (fmi2ValueReference)atol(argv[6 + i]);
    }
    command_vr = (fmi2ValueReference)atol(argv[9]);
    n = atol(argv[10]);
    ts = atof(argv[11]);
    delay = atof(argv[12]);
    preview = atof(argv[13]);
    r.l = atol(argv[14]);
    r.p = atol(argv[15]) + 1;
    init_repeat = atol(argv[16]) > 0 ? atol(argv[16]) : 1;
    rows = 4 + r.l + r.p + 1;
    cols = rows + 2;

    init = 1e30;
    for (i = 0; i < init_repeat; ++i) {  /* the instance of the last one steps */
        double elapsed;
        c = instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
        if (c == NULL) {
            return 4;
        }
        setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        set_real(c, &ts_vr, 1, &ts);
        enter(c);
        set_real(c, &delay_vr, 1, &delay);
        set_real(c, &preview_vr, 1, &preview);
        t0 = now();
        if (exit_init(c) != fmi2OK) {
            return 5;
        }
        elapsed = now() - t0;
        init = elapsed < init ? elapsed : init;
        if (i + 1 < init_repeat) {
            free_instance(c);
        }
    }

    input_rows = malloc(sizeof(double) * 3 * BLOCK);
    srand(1);
    for (i = 0; i < 3 * BLOCK; ++i) {
        input_rows[i] = ((double)rand() / RAND_MAX - 0.5) * (i % 3 == 0 ? 0.02 : (i % 3 == 1 ? 2.0 : 0.6));
    }
    W = malloc(sizeof(double) * (size_t)(rows * cols));
    z = calloc((size_t)cols, sizeof(double));
    y = calloc((size_t)cols, sizeof(double));
    for (i = 0; i < rows * cols; ++i) {
        W[i] = uniform(0.01);
    }
    r.Ku = malloc(sizeof(double) * (size_t)(r.l + 1));
    r.Kw = malloc(sizeof(double) * (size_t)r.p);
    r.c = calloc((size_t)(2 * r.l + 1), sizeof(double));
    r.w = calloc((size_t)(2 * r.p), sizeof(double));
    for (i = 0; i < 16; ++i) {
        r.F[i] = uniform(0.5);  /* a contraction, so that the loop stays finite */
    }
    for (i = 0; i < 4; ++i) {
        r.G[i] = uniform(1e-4);
        r.H[i] = uniform(0.01);
        r.ca[i] = uniform(10.0);
        r.Kx[i] = uniform(100.0);
        r.x[i] = 0.0;
    }
    for (i = 0; i < 15; ++i) {
        r.K[i] = uniform(0.1);
    }
    for (i = 0; i < r.l; ++i) {
        r.Ku[i] = uniform(1e-3);
    }
    for (i = 0; i < r.p; ++i) {
        r.Kw[i] = uniform(10.0);
    }
    r.u = 0.0;
    r.ch = 0;
    r.wh = 0;
    for (b = 0; b < BLOCKS; ++b) {
        double start = now(), elapsed;
        for (k = 0; k < BLOCK; ++k) {
            fmi2Real u;
            set_real(c, inputs, 3, input_rows + 3 * k);
            do_step(c, (double)(b * BLOCK + k) * ts, ts, fmi2True);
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

        start = now();
        for (k = 0; k < BLOCK; ++k) {
            sink += rings_step(&r, input_rows + 3 * k);
        }
        elapsed = (now() - start) / BLOCK;
        best_rings = elapsed < best_rings ? elapsed : best_rings;
    }
    for (k = 0; k < n; ++k) {
        const double *row = input_rows + 3 * (k % BLOCK);
        double start = now(), elapsed;
        set_real(c, inputs, 3, row);
        do_step(c, (double)(BLOCKS * BLOCK + k) * ts, ts, fmi2True);
        elapsed = now() - start;
        worst = elapsed > worst ? elapsed : worst;
    }
    free_instance(c);
    printf("init %.9g\nstep %.9g\nbare %.9g\nrings %.9g\nworst %.9g\nsink %g\n", init, best_step, best_bare,
           best_rings, worst, sink);
    free(r.Ku);
    free(r.Kw);
    free(r.c);
    free(r.w);
    free(W);
    free(z);
    free(y);
    free(input_rows);
    return 0;
}
