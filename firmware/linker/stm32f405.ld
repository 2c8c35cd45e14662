/* flatrate firmware replay — an STM32F405 (Crazyflie 2.x, Pixracer-class boards): 1 MiB flash at
 * 0x08000000, 128 KiB SRAM at 0x20000000 (.data, .bss: the autopilot, the replay's buffers, and
 * the heap region), 64 KiB CCM at 0x10000000 (the main stack; the CCM is not reachable by DMA,
 * which a stack does not need). Linked only, not run: the link fails when a region overflows.
 * STACK_SIZE and HEAP_SIZE are what the qemu run measured for today's code, rounded up
 * (docs/embedded.md). */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
  SRAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
  CCM   (rw)  : ORIGIN = 0x10000000, LENGTH = 64K
}
REGION_ALIAS("CODE", FLASH);
REGION_ALIAS("DATA", SRAM);
REGION_ALIAS("STACKMEM", CCM);
STACK_SIZE = DEFINED(FW_STACK_SIZE) ? FW_STACK_SIZE : 16K;
HEAP_SIZE = DEFINED(FW_HEAP_SIZE) ? FW_HEAP_SIZE : 4K;
INCLUDE sections.ld
