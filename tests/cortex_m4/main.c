/* Lockstep driver: steps the generated controller over the samples of inputs.h, prints one
 * line per step (return code and the torques' bit patterns in hex), then the SysTick count
 * of the step loop, of a calibration loop of known length, and the stack used. */
#include <stdint.h>

#include "eeso_controller.h"
#include "inputs.h"

void sh_write(const char *s);
uint32_t stack_used(void);

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static eeso_controller ctl;
static eeso_real taus[N_STEPS][2];
static int codes[N_STEPS];

static void put_hex(char *out, uint32_t v)
{
    int i;
    for (i = 7; i >= 0; --i) {
        out[i] = "0123456789abcdef"[v & 0xFu];
        v >>= 4;
    }
}

static uint32_t bits(eeso_real v)
{
    union { eeso_real f; uint32_t u; } b;
    b.f = v;
    return b.u;
}

static void put_line(const char *tag, uint32_t a, uint32_t b, uint32_t c)
{
    char line[40];
    int i = 0;
    while (tag[i]) {
        line[i] = tag[i];
        ++i;
    }
    line[i++] = ' ';
    put_hex(line + i, a);
    line[i + 8] = ' ';
    put_hex(line + i + 9, b);
    line[i + 17] = ' ';
    put_hex(line + i + 18, c);
    line[i + 26] = '\n';
    line[i + 27] = 0;
    sh_write(line);
}

static uint32_t ticks_since(uint32_t start) { return (start - SYST_CVR) & 0xFFFFFFu; }

int main(void)
{
    int k, rc;
    uint32_t start, loop_ticks, cal_ticks, n = CAL_LOOPS;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5; /* enabled, processor clock, no interrupt */
    rc = eeso_controller_init(&ctl, T[0], POSE[0], REF[0]);
    put_line("init", (uint32_t)rc, 0, 0);
    start = SYST_CVR;
    for (k = 0; k < N_STEPS; ++k) {
        codes[k] = eeso_controller_step(&ctl, T[k], POSE[k], REF[k], taus[k]);
    }
    loop_ticks = ticks_since(start);
    /* calibration: CAL_LOOPS iterations of a 2-instruction loop (subs, bne) */
    start = SYST_CVR;
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
    cal_ticks = ticks_since(start);
    for (k = 0; k < N_STEPS; ++k) {
        put_line("step", (uint32_t)codes[k], bits(taus[k][0]), bits(taus[k][1]));
    }
    put_line("ticks", loop_ticks, cal_ticks, (uint32_t)CAL_LOOPS);
    put_line("stack", stack_used(), 0, 0);
    return 0;
}
