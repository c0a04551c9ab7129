/*
 * frame.h: the test frame and the checksum shared by the firmware, its host build and the
 * hosted ECU example, so that every build prints the same numbers for the same bytes.
 *
 * The pattern is computed with integers only (no libm, no rand), so it is the same on
 * every target and compiler.
 */
#ifndef FW_FRAME_H
#define FW_FRAME_H

#include <stddef.h>
#include <stdint.h>

#define FW_FNV_OFFSET UINT64_C(0xcbf29ce484222325)

/* Grey test pattern of w x h pixels (row stride w): a 32-px checkerboard of levels 48 and
 * 192 with a fine diagonal texture (0..31) and white lines every 64 px. */
void fw_pattern_fill(uint8_t *img, int w, int h);

/* 64-bit FNV-1a of len bytes continued from h (start with FW_FNV_OFFSET). */
uint64_t fw_fnv1a64(uint64_t h, const uint8_t *data, size_t len);

/* h as 16 lower-case hex digits and a NUL into buf (17 bytes). */
void fw_hex64(uint64_t h, char buf[17]);

#endif
