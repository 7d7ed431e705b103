// Many frames of a LIGGGHTS/LAMMPS text dump in one call: headers scanned and rows parsed into one
// column-major array.  Free of Python; the nanobind layer (bindings.cpp) owns the buffers and the GIL.
//
// Only *regular* frames are taken: header items in the canonical spelling the engines write (ITEM: TIMESTEP,
// TIME, UNITS, NUMBER OF ..., BOX BOUNDS ..., then ATOMS|ENTRIES <names>), each value one decimal number
// (digits, '.', exponent: nothing else), rows that the row parser accepts and exactly as many as NUMBER OF
// says, a last frame whose last row ends with a newline.  The first frame that is anything else (an unknown
// item, another spelling, a blank line in the header, a malformed or missing row, a cut-short end) ends
// the batch: the caller reads it with its general reader, which names the error, and calls again after it.
// A batch also ends before a frame whose column item, UNITS value or box form differs from its first frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace silowf_io {

struct FrameBatch {
  // per frame taken
  std::vector<std::int64_t> step;
  std::vector<std::int64_t> n;            // NUMBER OF ATOMS|ENTRIES (= its rows)
  std::vector<std::size_t> data_start;    // byte offset of the first data row
  std::vector<std::size_t> data_end;      // offset of the next frame's first ITEM line, or the file's end
  std::vector<double> time;               // ITEM: TIME (NaN where the frame has none)
  std::vector<std::uint8_t> has_time;
  std::vector<double> box;                // 3 x box_cols values per frame (row-major), if box_cols > 0
  // common to the batch (from its first frame)
  std::string columns;  // the column item without "ITEM:": "ATOMS id type x ..." or "ENTRIES c_1[1] ..."
  int ncol = 0;         // names in `columns`
  bool has_units = false;
  std::string units;    // the UNITS value as written (stripped)
  int box_cols = -1;    // 0: no BOX BOUNDS, 2 or 3 (triclinic); -1 before the first frame
  std::size_t text_bytes = 0;  // of the frames' rows
  std::size_t stop = 0;        // offset of the first frame not taken (== file length: all taken)

  std::size_t frames() const { return step.size(); }
  std::size_t total_rows() const;
  void truncate(std::size_t frames);  // keep the first `frames` frames (stop = the next one's header)
  std::vector<std::size_t> header_start;  // offset of each frame's first ITEM line
};

// Phase 1: headers and row ranges of the regular frames from byte `pos` of buf[0, len), at most
// `max_bytes` of row text in all (at least one frame).
FrameBatch scan_headers(const char* buf, std::size_t len, std::size_t pos, std::size_t max_bytes);

// Phase 2: the rows of the batch's frames into out[k * stride + row] (stride >= batch.total_rows(), frames'
// rows consecutive in file order); frames over `part_bytes` of text are cut into up to `threads` parts, the
// others are spread over `threads` threads.  A frame whose rows are malformed or not NUMBER OF in count is
// dropped with the ones after it (batch.truncate).  Results do not depend on `threads`.
void parse_batch(const char* buf, FrameBatch& batch, double* out, std::size_t stride, int threads,
                 std::size_t part_bytes);

}  // namespace silowf_io
