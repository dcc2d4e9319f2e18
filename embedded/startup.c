/* startup.c - reset handler and vector table for the Cortex-M4F of QEMU's mps2-an386 (see README.md). */
#include <stdlib.h>

/* From mps2-an386.ld. */
extern unsigned long _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];

/* From newlib / libgloss (rdimon): semihosting file handles and the constructor walk. */
extern void initialise_monitor_handles(void);
extern void __libc_init_array(void);
extern int main(void);

void Reset_Handler(void);
void Fault_Handler(void);
void _init(void);
void _fini(void);

/* --gc-sections keeps this through KEEP(*(.vectors)) in the linker script. */
__attribute__((section(".vectors"), used))
static const struct {
    void *initial_sp;
    void (*handler[15])(void);
} vectors = {
    _estack,
    {
        Reset_Handler,  /* 1  Reset */
        Fault_Handler,  /* 2  NMI */
        Fault_Handler,  /* 3  HardFault */
        Fault_Handler,  /* 4  MemManage */
        Fault_Handler,  /* 5  BusFault */
        Fault_Handler,  /* 6  UsageFault */
        0, 0, 0, 0,     /* 7-10 reserved */
        Fault_Handler,  /* 11 SVCall */
        Fault_Handler,  /* 12 DebugMonitor */
        0,              /* 13 reserved */
        Fault_Handler,  /* 14 PendSV */
        Fault_Handler   /* 15 SysTick */
    }
};

/* No floating point here: this runs with the FPU still disabled. */
__attribute__((noinline)) static void start_c(void)
{
    unsigned long *src = _sidata, *dst = _sdata;
    while (dst < _edata) {
        *dst++ = *src++;
    }
    for (dst = _sbss; dst < _ebss; ) {
        *dst++ = 0;
    }
    initialise_monitor_handles();
    __libc_init_array();
    exit(main());
}

void Reset_Handler(void)
{
    /* CPACR: full access to CP10 and CP11 (bits 20-23), before the first FP instruction. */
    volatile unsigned long *const cpacr = (volatile unsigned long *)0xE000ED88UL;
    *cpacr |= 0xFUL << 20;
    __asm__ volatile ("dsb\n\tisb" ::: "memory");
    start_c();
    for (;;) {
    }
}

/* A fault: say so and stop QEMU with a non-zero status, through semihosting alone (no libc). */
void Fault_Handler(void)
{
    static const char msg[] = "embedded: fault (HardFault or other exception); stopping\n";
    register unsigned long op __asm__("r0");
    register const void *arg __asm__("r1");
    op = 0x04;                      /* SYS_WRITE0 */
    arg = msg;
    __asm__ volatile ("bkpt 0xab" : "+r"(op) : "r"(arg) : "memory");
    op = 0x18;                      /* SYS_EXIT */
    arg = (const void *)0x20023UL;  /* ADP_Stopped_RunTimeErrorUnknown: QEMU exits with status 1 */
    __asm__ volatile ("bkpt 0xab" : "+r"(op) : "r"(arg) : "memory");
    for (;;) {
    }
}

/* __libc_init_array calls these; there is no crt0 (-nostartfiles). */
void _init(void) {}
void _fini(void) {}
