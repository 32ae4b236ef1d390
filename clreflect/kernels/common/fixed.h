/* fixed.h: the rasterizer's fixed-point screen space.
 *
 * Screen space: x right, y down, pixel (i, j) covers [i, i+1) x [j, j+1), sampled at
 * its centre. Vertices snap once to 1/2^CLR_SUBPIXEL_BITS pixel. Setup clips every
 * triangle to a guard band of CLR_GUARD_BAND pixels around the viewport, so snapped
 * coordinates stay within +-(CLR_GUARD_BAND + CLR_MAX_VIEWPORT) * 2^bits; edge
 * coefficients (differences) then need 1 bit more, the per-pixel steps inside a tile
 * stay below 2^30, and only the per-tile start value needs 64 bits (see raster.cl).
 */
#ifndef CLR_FIXED_H
#define CLR_FIXED_H

#ifndef CLR_SUBPIXEL_BITS
#define CLR_SUBPIXEL_BITS 4
#endif
#ifndef CLR_GUARD_BAND
#define CLR_GUARD_BAND 8192
#endif
#ifndef CLR_MAX_VIEWPORT
#define CLR_MAX_VIEWPORT 8192
#endif

#define CLR_SUBPIXELS (1 << CLR_SUBPIXEL_BITS)
#define CLR_HALF_SUBPIXELS (1 << (CLR_SUBPIXEL_BITS - 1))

#endif
