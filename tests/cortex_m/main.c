/* Lockstep driver: steps the generated controller over the samples of inputs.h and prints,
 * per step, the return code and the torques' bit patterns in hex (one word for a 32-bit
 * eeso_real, two for a double, low word first); then the SysTick count of all steps
 * together and of the longest one (each step is timed on its own, so the printing between
 * steps is not counted), the count of a calibration loop of known length, and the stack
 * used. Nothing is kept in RAM per step (the micro:bit has 16 KiB). */
#include <stdint.h>
#include <string.h>

#include "eeso_controller.h"
#include "inputs.h"

void sh_write(const char *s);
uint32_t stack_used(void);

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define WORDS ((int)(sizeof(eeso_real) / 4u))

static eeso_controller ctl;

static void put_hex(char *out, uint32_t v)
{
    int i;
    for (i = 7; i >= 0; --i) {
        out[i] = "0123456789abcdef"[v & 0xFu];
        v >>= 4;
    }
}

static void put_line(const char *tag, const uint32_t *w, int n)
{
    char line[96];
    int i = 0, k;
    while (tag[i]) {
        line[i] = tag[i];
        ++i;
    }
    for (k = 0; k < n; ++k) {
        line[i++] = ' ';
        put_hex(line + i, w[k]);
        i += 8;
    }
    line[i++] = '\n';
    line[i] = 0;
    sh_write(line);
}

static uint32_t ticks_since(uint32_t start) { return (start - SYST_CVR) & 0xFFFFFFu; }

int main(void)
{
    int k, rc;
    uint32_t w[1 + 2 * 2], start, dt, total = 0, longest = 0, n = CAL_LOOPS;
    eeso_real tau[2];
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5; /* enabled, processor clock, no interrupt */
    rc = eeso_controller_init(&ctl, T[0], POSE[0], REF[0]);
    w[0] = (uint32_t)rc;
    put_line("init", w, 1);
    for (k = 0; k < N_STEPS; ++k) {
        start = SYST_CVR;
        rc = eeso_controller_step(&ctl, T[k], POSE[k], REF[k], tau);
        dt = ticks_since(start);
        total += dt;
        longest = dt > longest ? dt : longest;
        w[0] = (uint32_t)rc;
        memcpy(&w[1], tau, sizeof(tau));
        put_line("step", w, 1 + 2 * WORDS);
    }
    /* calibration: CAL_LOOPS iterations of a 2-instruction loop (subs, bne), and an empty
     * measurement (the reads of SysTick around a step) */
    start = SYST_CVR;
    __asm__ volatile(".syntax unified\n1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
    w[1] = ticks_since(start);
    start = SYST_CVR;
    w[2] = ticks_since(start);
    w[0] = total;
    w[3] = longest;
    put_line("ticks", w, 4);
    w[0] = stack_used();
    put_line("stack", w, 1);
    return 0;
}
