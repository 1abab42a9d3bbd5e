/*
 * perf_driver.c: replays recorded closed-loop inputs into one controller step, for
 * benchmarks/perf.py. Not part of any generated folder.
 *
 * It is included at the end of an adapter (written by perf.py) that defines
 *     BENCH_N                      plant order
 *     typedef ... bench_real;      the step's real type
 *     static void bench_init(void);
 *     BENCH_NR                     reference reals per sample (1: y_r; 2: y_r, y_r')
 *     static int bench_step(const bench_real x[BENCH_N], const bench_real *r, bench_real *u);
 * the adapter calling the measured step function, compiled in its own translation unit.
 *
 *     driver INPUTS STEPS count          run STEPS samples once (for callgrind)
 *     driver INPUTS STEPS trace          the same, printing "status u" per sample (u as %a)
 *     driver INPUTS STEPS time REPEATS   REPEATS timed runs; prints the median ns per sample
 * INPUTS holds STEPS rows of BENCH_N + BENCH_NR doubles (x_1..x_n, r), native byte order.
 * Compiled with -D_POSIX_C_SOURCE=199309L (clock_gettime). Each run starts from bench_init().
 * Prints "refused=R" (samples whose status has a bit
 * above bit 0, i.e. not OK or SATURATED) last.
 */

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static volatile double sink;

static long run(const bench_real *x, const bench_real *yr, long steps, int trace)
{
    long k, refused = 0;
    bench_real u = 0;
    bench_init();
    for (k = 0; k < steps; ++k) {
        const int rc = bench_step(x + k * BENCH_N, yr + k * BENCH_NR, &u);
        if ((rc & ~1) != 0) {
            ++refused;
        }
        if (trace) {
            printf("%d %a\n", rc, (double)u);
        }
        sink += (double)u;
    }
    return refused;
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int by_value(const void *a, const void *b)
{
    const double p = *(const double *)a, q = *(const double *)b;
    return (p > q) - (p < q);
}

int main(int argc, char **argv)
{
    FILE *f;
    long steps, k, refused = 0;
    int i;
    double *raw;
    bench_real *x, *yr;

    if (argc < 4 || (steps = atol(argv[2])) < 1) {
        fprintf(stderr, "usage: %s INPUTS STEPS count|trace|time [REPEATS]\n", argv[0]);
        return 1;
    }
    raw = malloc(sizeof *raw * (size_t)steps * (BENCH_N + BENCH_NR));
    x = malloc(sizeof *x * (size_t)steps * BENCH_N);
    yr = malloc(sizeof *yr * (size_t)steps * BENCH_NR);
    f = fopen(argv[1], "rb");
    if (raw == NULL || x == NULL || yr == NULL || f == NULL
        || fread(raw, sizeof *raw, (size_t)steps * (BENCH_N + BENCH_NR), f) != (size_t)steps * (BENCH_N + BENCH_NR)) {
        fprintf(stderr, "cannot read %ld samples from %s\n", steps, argv[1]);
        return 1;
    }
    fclose(f);
    for (k = 0; k < steps; ++k) {
        for (i = 0; i < BENCH_N; ++i) {
            x[k * BENCH_N + i] = (bench_real)raw[k * (BENCH_N + BENCH_NR) + i];
        }
        for (i = 0; i < BENCH_NR; ++i) {
            yr[k * BENCH_NR + i] = (bench_real)raw[k * (BENCH_N + BENCH_NR) + BENCH_N + i];
        }
    }
    if (!strcmp(argv[3], "count") || !strcmp(argv[3], "trace")) {
        refused = run(x, yr, steps, argv[3][0] == 't');
    } else if (!strcmp(argv[3], "time") && argc > 4 && atoi(argv[4]) > 0) {
        const int repeats = atoi(argv[4]);
        double *ns = malloc(sizeof *ns * (size_t)repeats);
        if (ns == NULL) {
            return 1;
        }
        for (i = 0; i < repeats; ++i) {
            const double t0 = now_ns();
            refused = run(x, yr, steps, 0);
            ns[i] = (now_ns() - t0) / (double)steps;
        }
        qsort(ns, (size_t)repeats, sizeof *ns, by_value);
        printf("median_ns=%.3f min_ns=%.3f\n", ns[repeats / 2], ns[0]);
        free(ns);
    } else {
        fprintf(stderr, "unknown mode %s\n", argv[3]);
        return 1;
    }
    printf("refused=%ld\n", refused);
    free(raw);
    free(x);
    free(yr);
    return 0;
}
