/* Bare-metal start-up for QEMU's microbit (Cortex-M0), mps2-an385 (M3) and mps2-an386 (M4):
 * vector table, .data/.bss, the FPU on where there is one, main, exit.
 * Output goes through Arm semihosting (bkpt 0xAB); no C library start-up is used. */
#include <stdint.h>

extern uint32_t _data_load, _data_start, _data_end, _bss_start, _bss_end;
extern uint32_t _stack_bottom, _stack_top;
extern int main(void);
void reset_handler(void);
void fault_handler(void);

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&_stack_top), reset_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler,
    0, fault_handler, fault_handler,
};

static int semihost(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void sh_write(const char *s) { semihost(0x04, s); }           /* SYS_WRITE0 */
void sh_exit(int ok)                                           /* SYS_EXIT */
{
    semihost(0x18, (const void *)(ok ? 0x20026 : 0x20023));  /* ApplicationExit / RunTimeError */
    for (;;) {
    }
}

void fault_handler(void)
{
    sh_write("FAULT\n");
    sh_exit(0);
}

void reset_handler(void)
{
    uint32_t *src = &_data_load, *dst = &_data_start;
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    while (dst < &_data_end) {
        *dst++ = *src++;
    }
    for (dst = &_bss_start; dst < &_bss_end; ++dst) {
        *dst = 0;
    }
    /* paint the stack below the current frame, to measure the deepest use afterwards */
    for (dst = &_stack_bottom; dst < sp - 16; ++dst) {
        *dst = 0xDEADBEEFu;
    }
#ifdef __ARM_FP
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;  /* CPACR: CP10, CP11 full access */
    __asm__ volatile("dsb\n isb");
#endif
    sh_exit(main() == 0);
}

/* bytes of stack ever written below the top (the painted words that changed) */
uint32_t stack_used(void)
{
    const uint32_t *p = &_stack_bottom;
    while (p < &_stack_top && *p == 0xDEADBEEFu) {
        ++p;
    }
    return (uint32_t)((const char *)&_stack_top - (const char *)p);
}
