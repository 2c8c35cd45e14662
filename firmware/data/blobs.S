/* flatrate firmware replay — the recorded tick records (scripts/firmware-record), embedded as
 * read-only data in both builds (the assembler finds the files through -Wa,-I<this folder>). */
    .section .rodata.fw_blobs, "a"
    .balign 4
    .global fw_blob_firefly
    .global fw_blob_firefly_end
fw_blob_firefly:
    .incbin "firefly.bin"
fw_blob_firefly_end:
    .balign 4
    .global fw_blob_quad
    .global fw_blob_quad_end
fw_blob_quad:
    .incbin "quad.bin"
fw_blob_quad_end:
    .section .note.GNU-stack, "", %progbits
