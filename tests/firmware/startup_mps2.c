/* Start-up for the firmware test on the MPS2 AN386 board model (Cortex-M4F): the vector table,
 * then .data copied from flash and .bss zeroed, the FPU enabled, C++ constructors run, stdout
 * opened through semihosting, main(), and exit() with its status (QEMU exits with it). A fault
 * prints its name and exits with status 3. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

extern uint32_t __data_load, __data_start, __data_end, __bss_start__, __bss_end__, __stack_top;
extern void __libc_init_array(void);
extern void initialise_monitor_handles(void);
extern int main(void);

/* what the toolchain's start files would define (the firmware links without them: -nostartfiles) */
void* __dso_handle = &__dso_handle;
void _init(void) {}
void _fini(void) {}

void reset_handler(void);
static void fault_handler(void);

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top), reset_handler, fault_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler, 0, fault_handler,
    fault_handler};

void reset_handler(void) {
  memcpy(&__data_start, &__data_load, (size_t)((char*)&__data_end - (char*)&__data_start));
  memset(&__bss_start__, 0, (size_t)((char*)&__bss_end__ - (char*)&__bss_start__));
  /* CPACR: full access to the coprocessors CP10 and CP11 (the FPU) before any float code */
  *(volatile uint32_t*)0xE000ED88u |= 0xFu << 20;
  __asm volatile("dsb\n\tisb");
  initialise_monitor_handles();
  __libc_init_array();
  exit(main());
}

static void fault_handler(void) {
  uint32_t ipsr;
  __asm volatile("mrs %0, ipsr" : "=r"(ipsr));
  printf("fault: exception %lu\n", (unsigned long)(ipsr & 0x1FFu));
  exit(3);
}
