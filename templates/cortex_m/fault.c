/* Fault reporter for the cfgen test image: prints the exception number, the
 * stacked PC and the fault status registers through raw semihosting (no
 * newlib state needed), then ends the run with a non-zero status. */
#include <stdint.h>

void cfgen_fault(const uint32_t *frame);

static void semi_write0(const char *s)
{
    register uint32_t r0 __asm__("r0") = 0x04; /* SYS_WRITE0 */
    register const char *r1 __asm__("r1") = s;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

static void semi_exit_failure(void)
{
    register uint32_t r0 __asm__("r0") = 0x18;    /* SYS_EXIT */
    register uint32_t r1 __asm__("r1") = 0x20023; /* ADP_Stopped_RunTimeErrorUnknown */
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

static char *put_hex(char *p, uint32_t v)
{
    int i;
    for (i = 7; i >= 0; --i)
        *p++ = "0123456789abcdef"[(v >> (4 * i)) & 0xFu];
    return p;
}

void cfgen_fault(const uint32_t *frame)
{
    static char line[96];
    static const char *const names[] = {" ipsr=", " pc=", " cfsr=", " hfsr=", " mmfar=", " bfar="};
    uint32_t ipsr, vals[6];
    char *p = line;
    const char *tag = "CFGEN FAULT";
    unsigned i;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    vals[0] = ipsr;
    vals[1] = frame[6];                              /* stacked PC */
    vals[2] = *(volatile uint32_t *)0xE000ED28u;     /* CFSR */
    vals[3] = *(volatile uint32_t *)0xE000ED2Cu;     /* HFSR */
    vals[4] = *(volatile uint32_t *)0xE000ED34u;     /* MMFAR */
    vals[5] = *(volatile uint32_t *)0xE000ED38u;     /* BFAR */
    while (*tag) *p++ = *tag++;
    for (i = 0; i < 6; ++i) {
        const char *n = names[i];
        while (*n) *p++ = *n++;
        p = put_hex(p, vals[i]);
    }
    *p++ = '\n';
    *p = '\0';
    semi_write0(line);
    for (;;) semi_exit_failure();
}
