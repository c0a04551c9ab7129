/*
 * core/pack_layout.h: the byte layout of an eigcal-lut binary pack (not installed), the one
 * definition shared by the writer (src/host/io/lut_io.c) and the reader
 * (src/core/remap_pack.c). docs/remap-formats.md ("Binary pack") is the description; every
 * multi-byte field is little-endian.
 *
 * File: a header of PACK_HEADER_BYTES, then n records of PACK_RECORD_BYTES (zero-padded),
 * then the tables, each on a PACK_TABLE_ALIGN boundary. Offsets below are from the start
 * of the header or of the record; the _SIZE of a field is its width in bytes.
 */
#ifndef EIGCAL_CORE_PACK_LAYOUT_H
#define EIGCAL_CORE_PACK_LAYOUT_H

#define PACK_MAGIC          "EIGCALUT"   /* 8 bytes, no NUL */
#define PACK_MAGIC_SIZE     8
#define PACK_VERSION        1u
#define PACK_HEADER_BYTES   40u
#define PACK_RECORD_BYTES   256u
#define PACK_TABLE_ALIGN    16u
#define PACK_MAX_VIEWS      4096u        /* the reader's limit on the view count */

/* file header */
#define PACK_H_MAGIC        0            /* char[8] */
#define PACK_H_VERSION      8            /* u32 */
#define PACK_H_NVIEWS       12           /* u32 */
#define PACK_H_CALIB_HASH   16           /* u64, FNV-1a 64 of the calibration file */
#define PACK_H_SRC_WIDTH    24           /* u32 */
#define PACK_H_SRC_HEIGHT   28           /* u32 */
#define PACK_H_HEADER_SIZE  32           /* u32, PACK_HEADER_BYTES */
#define PACK_H_RECORD_SIZE  36           /* u32, PACK_RECORD_BYTES */
#define PACK_H_END          40

/* view record */
#define PACK_R_NAME         0            /* char[PACK_R_NAME_SIZE], NUL-padded */
#define PACK_R_NAME_SIZE    32
#define PACK_R_FORMAT       32           /* u32, enum eigcal_remap_format */
#define PACK_R_WIDTH        36           /* u32 */
#define PACK_R_HEIGHT       40           /* u32 */
#define PACK_R_MESH_LOG2    44           /* u32 */
#define PACK_R_FRAC_BITS    48           /* u32 */
#define PACK_R_COLS         52           /* u32 */
#define PACK_R_ROWS         56           /* u32 */
#define PACK_R_STRIDE       60           /* u32, bytes per table row */
#define PACK_R_MAP_BYTES    64           /* u32 */
#define PACK_R_FRAC_BYTES   68           /* u32, OPENCV only, else 0 */
#define PACK_R_MASK_BYTES   72           /* u32, 0 without a mask */
#define PACK_R_VIEW_KIND    76           /* u32, enum of eigcal_view kinds */
#define PACK_R_FOCAL        80           /* f64 */
#define PACK_R_CX           88           /* f64 */
#define PACK_R_CY           96           /* f64 */
#define PACK_R_ROT          104          /* f64[9], row-major, view frame to camera frame */
#define PACK_R_ERR_MAX      176          /* f64, px */
#define PACK_R_ERR_RMS      184          /* f64, px */
#define PACK_R_OFF_MAP      192          /* u64, file offset */
#define PACK_R_OFF_FRAC     200          /* u64, 0 if none */
#define PACK_R_OFF_MASK     208          /* u64, 0 if none */
#define PACK_R_OFF_SPANS    216          /* u64, 0 if none */
#define PACK_R_SPAN_RUNS    224          /* u32, k, 0 if none */
#define PACK_R_SPANS_BYTES  228          /* u32 */
/* The table check of eigcal-lut (zero in packs written before it: "not checked"). */
#define PACK_R_CHECK_TOL    232          /* f64, --max-error px */
#define PACK_R_CHECK_MASKED 240          /* u32, valid pixels masked for their table error */
#define PACK_R_CHECK_VALID  244          /* u32, valid pixels after the check */
#define PACK_R_CHECK_BEFORE 248          /* f64, max table error before masking, px */
#define PACK_R_END          256          /* the end of the record */

/* Compile-time checks (C99: an array of negative size does not compile). Each field ends
 * where the next begins, the header and the record hold their fields, and the 8-byte
 * fields are 8-byte aligned within the record. */
#define PACK_ASSERT(name, cond) typedef char pack_layout_check_##name[(cond) ? 1 : -1]
PACK_ASSERT(magic, sizeof PACK_MAGIC == PACK_MAGIC_SIZE + 1
                   && PACK_H_MAGIC + PACK_MAGIC_SIZE == PACK_H_VERSION);
PACK_ASSERT(header_u32, PACK_H_VERSION + 4 == PACK_H_NVIEWS
                        && PACK_H_NVIEWS + 4 == PACK_H_CALIB_HASH);
PACK_ASSERT(header_hash, PACK_H_CALIB_HASH + 8 == PACK_H_SRC_WIDTH);
PACK_ASSERT(header_tail, PACK_H_SRC_WIDTH + 4 == PACK_H_SRC_HEIGHT
                         && PACK_H_SRC_HEIGHT + 4 == PACK_H_HEADER_SIZE
                         && PACK_H_HEADER_SIZE + 4 == PACK_H_RECORD_SIZE
                         && PACK_H_RECORD_SIZE + 4 == PACK_H_END);
PACK_ASSERT(header_size, PACK_H_END == PACK_HEADER_BYTES);
PACK_ASSERT(record_name, PACK_R_NAME + PACK_R_NAME_SIZE == PACK_R_FORMAT);
PACK_ASSERT(record_u32, PACK_R_FORMAT + 4 * 12 == PACK_R_FOCAL
                        && PACK_R_WIDTH == PACK_R_FORMAT + 4 && PACK_R_HEIGHT == PACK_R_FORMAT + 8
                        && PACK_R_MESH_LOG2 == PACK_R_FORMAT + 12
                        && PACK_R_FRAC_BITS == PACK_R_FORMAT + 16
                        && PACK_R_COLS == PACK_R_FORMAT + 20 && PACK_R_ROWS == PACK_R_FORMAT + 24
                        && PACK_R_STRIDE == PACK_R_FORMAT + 28
                        && PACK_R_MAP_BYTES == PACK_R_FORMAT + 32
                        && PACK_R_FRAC_BYTES == PACK_R_FORMAT + 36
                        && PACK_R_MASK_BYTES == PACK_R_FORMAT + 40
                        && PACK_R_VIEW_KIND == PACK_R_FORMAT + 44);
PACK_ASSERT(record_f64, PACK_R_FOCAL % 8 == 0 && PACK_R_CX == PACK_R_FOCAL + 8
                        && PACK_R_CY == PACK_R_CX + 8 && PACK_R_ROT == PACK_R_CY + 8
                        && PACK_R_ERR_MAX == PACK_R_ROT + 9 * 8
                        && PACK_R_ERR_RMS == PACK_R_ERR_MAX + 8);
PACK_ASSERT(record_u64, PACK_R_OFF_MAP == PACK_R_ERR_RMS + 8 && PACK_R_OFF_MAP % 8 == 0
                        && PACK_R_OFF_FRAC == PACK_R_OFF_MAP + 8
                        && PACK_R_OFF_MASK == PACK_R_OFF_FRAC + 8
                        && PACK_R_OFF_SPANS == PACK_R_OFF_MASK + 8);
PACK_ASSERT(record_spans, PACK_R_SPAN_RUNS == PACK_R_OFF_SPANS + 8
                          && PACK_R_SPANS_BYTES == PACK_R_SPAN_RUNS + 4
                          && PACK_R_CHECK_TOL == PACK_R_SPANS_BYTES + 4);
PACK_ASSERT(record_check, PACK_R_CHECK_TOL % 8 == 0 && PACK_R_CHECK_MASKED == PACK_R_CHECK_TOL + 8
                          && PACK_R_CHECK_VALID == PACK_R_CHECK_MASKED + 4
                          && PACK_R_CHECK_BEFORE == PACK_R_CHECK_VALID + 4
                          && PACK_R_CHECK_BEFORE % 8 == 0
                          && PACK_R_END == PACK_R_CHECK_BEFORE + 8);
PACK_ASSERT(record_size, PACK_R_END <= PACK_RECORD_BYTES && PACK_RECORD_BYTES % 8 == 0);
PACK_ASSERT(table_align, PACK_TABLE_ALIGN % 4 == 0);

#endif
