// Writes PNG fixtures for the simulator's tests (floor plans, the reader's round trips) with
// libpng directly: the library itself only reads PNGs.
#include "sim/png_test_helpers.h"

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <memory>

namespace tp::sim::testing {

namespace {
struct FileCloser {
  void operator()(FILE* f) const { if (f) std::fclose(f); }
};
void on_png_error(png_structp png, png_const_charp) { png_longjmp(png, 1); }
void on_png_warning(png_structp, png_const_charp) {}
}  // namespace

Status write_png(const std::string& path, const uint8_t* pixels, int width, int height, int channels,
                 ErrorDetail* detail) {
  if (!pixels) return fail(detail, TP_ERR_NULL_ARGUMENT, "png: pixels is null");
  if (width < 1 || height < 1 || (channels != 1 && channels != 3 && channels != 4))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "png: bad image %dx%dx%d", width, height, channels);
  std::unique_ptr<FILE, FileCloser> f(std::fopen(path.c_str(), "wb"));
  if (!f) return fail(detail, TP_ERR_IO, "png: cannot create '%s'", path.c_str());
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, on_png_error, on_png_warning);
  if (!png) return fail(detail, TP_ERR_OUT_OF_MEMORY, "png: cannot create writer");
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    return fail(detail, TP_ERR_IO, "png: writing '%s' failed", path.c_str());
  }
  png_init_io(png, f.get());
  const int type = channels == 1 ? PNG_COLOR_TYPE_GRAY : channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGBA;
  png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, type, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < height; ++y)
    png_write_row(png, const_cast<png_bytep>(pixels + size_t(y) * size_t(width) * size_t(channels)));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return TP_OK;
}

}  // namespace tp::sim::testing
