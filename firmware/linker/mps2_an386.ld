/* flatrate firmware replay — qemu's mps2-an386 (Cortex-M4F): 4 MiB SSRAM1 at 0 for the code,
 * 4 MiB SSRAM2/3 at 0x20000000 for data and stack. Roomy on purpose: this is the map the replay
 * runs in, whatever today's sizes are; stm32f405.ld is the map that must fit. */
MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
REGION_ALIAS("DATA", RAM);
REGION_ALIAS("STACKMEM", RAM);
STACK_SIZE = 64K;
HEAP_SIZE = 256K;
INCLUDE sections.ld
