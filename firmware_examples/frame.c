/* The test frame and checksum of the firmware example (see frame.h). */
#include "frame.h"

void fw_pattern_fill(uint8_t *img, int w, int h)
{
    int x, y;
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            int v = (((x >> 5) ^ (y >> 5)) & 1) ? 192 : 48;
            v += (x * 7 + y * 13) & 31;
            if ((x & 63) == 0 || (y & 63) == 0) v = 255;
            img[(size_t)y * (size_t)w + (size_t)x] = (uint8_t)v;
        }
}

uint64_t fw_fnv1a64(uint64_t h, const uint8_t *data, size_t len)
{
    size_t i;
    for (i = 0; i < len; i++) {
        h ^= data[i];
        h *= UINT64_C(0x100000001b3);
    }
    return h;
}

void fw_hex64(uint64_t h, char buf[17])
{
    static const char digits[] = "0123456789abcdef";
    int i;
    for (i = 15; i >= 0; i--) {
        buf[i] = digits[h & 15u];
        h >>= 4;
    }
    buf[16] = '\0';
}
