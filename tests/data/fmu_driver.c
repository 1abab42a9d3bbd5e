/*
 * A minimal FMI 2.0 co-simulation master for tests/test_fmu.py, compiled with a closed-loop FMU's
 * sources under ASan and UBSan: two instances in one process (b in steps of two samples), every
 * refusal path of the wrapper once, then both freed. Prints "x1 a b" (both runs' final x_1, which
 * must be equal) and exits 0 when every call returned what it should. GUID and STEPS come from -D.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int logged;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    (void)message;
    logged++;
}

#define CHECK(cond) do { if (!(cond)) { fprintf(stderr, "failed: %s (line %d)\n", #cond, __LINE__); return 1; } } while (0)

static fmi2Component start(const fmi2CallbackFunctions *cb, const char *name)
{
    fmi2Component c = fmi2Instantiate(name, fmi2CoSimulation, GUID, "file:///nowhere", cb, fmi2False, fmi2False);

    if (c == NULL || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK
        || fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        return NULL;
    }
    return c;
}

int main(void)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    const fmi2ValueReference x1 = 0u, bad = 999u;
    const char *long_name = "an instance name longer than the sixty-three characters the FMU keeps of it";
    fmi2Component a = start(&cb, "a"), b = start(&cb, long_name);
    fmi2Real xa = 0.0, xb = 0.0, v = 1.0;
    fmi2Integer refused = -1;
    long k;

    CHECK(a != NULL && b != NULL);
    CHECK(fmi2Instantiate("c", fmi2CoSimulation, "{not-this-fmu}", "", &cb, fmi2False, fmi2False) == NULL);
    CHECK(fmi2Instantiate("c", fmi2ModelExchange, GUID, "", &cb, fmi2False, fmi2False) == NULL);
    for (k = 0; k < STEPS; k++) {
        CHECK(fmi2DoStep(a, (double)k * DT, DT, fmi2True) == fmi2OK);
        if (k % 2 == 0) {
            CHECK(fmi2DoStep(b, (double)k * DT, 2.0 * DT, fmi2True) == fmi2OK);
        }
    }
    CHECK(fmi2GetReal(a, &x1, 1u, &xa) == fmi2OK && fmi2GetReal(b, &x1, 1u, &xb) == fmi2OK);
    logged = 0;
    CHECK(fmi2DoStep(a, (double)STEPS * DT, 1.5 * DT, fmi2True) == fmi2Error);
    CHECK(fmi2DoStep(a, 0.0, DT, fmi2True) == fmi2Error);
    CHECK(fmi2GetReal(a, &bad, 1u, &v) == fmi2Error);
    CHECK(fmi2SetReal(a, &x1, 1u, &v) == fmi2Error);  /* an output */
    CHECK(fmi2GetInteger(a, &bad, 1u, &refused) == fmi2Error);
    CHECK(fmi2GetFMUstate(a, NULL) == fmi2Error);
    CHECK(fmi2SetupExperiment(a, fmi2False, 0.0, 1.0, fmi2False, 0.0) == fmi2Error);
    CHECK(logged == 7);
    CHECK(fmi2Terminate(a) == fmi2OK && fmi2DoStep(a, (double)STEPS * DT, DT, fmi2True) == fmi2Error);
    CHECK(fmi2Reset(a) == fmi2OK && fmi2EnterInitializationMode(a) == fmi2OK && fmi2ExitInitializationMode(a) == fmi2OK);
    CHECK(fmi2DoStep(a, 0.0, DT, fmi2True) == fmi2OK);
    printf("x1 %.17g %.17g\n", xa, xb);
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
    return 0;
}
