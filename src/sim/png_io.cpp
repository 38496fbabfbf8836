#include "sim/png_io.h"

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <memory>

namespace tp::sim {

namespace {

struct FileCloser {
  void operator()(FILE* f) const { if (f) std::fclose(f); }
};

void on_png_error(png_structp png, png_const_charp msg) {
  auto* detail = static_cast<ErrorDetail*>(png_get_error_ptr(png));
  if (detail) fail(detail, TP_ERR_PARSE, "png: %s", msg);
  png_longjmp(png, 1);
}
void on_png_warning(png_structp, png_const_charp) {}

// bytes in memory as libpng's input
struct MemoryInput {
  const uint8_t* data;
  std::size_t size, at;
};
void read_memory(png_structp png, png_bytep out, png_size_t n) {
  auto* in = static_cast<MemoryInput*>(png_get_io_ptr(png));
  if (n > in->size - in->at) png_error(png, "unexpected end of data");
  std::memcpy(out, in->data + in->at, n);
  in->at += n;
}

// Decodes a PNG whose 8 signature bytes were read already from the input `attach` sets up.
template <typename Attach>
Status decode(Attach attach, const char* source, const PngLimits& limits, Image8* out, ErrorDetail* detail) {
  ErrorDetail local;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &local, on_png_error, on_png_warning);
  if (!png) return fail(detail, TP_ERR_OUT_OF_MEMORY, "png: cannot create reader");
  png_infop info = png_create_info_struct(png);
  Image8 img;
  std::vector<png_bytep> rows;
  // set before the jump point: a longjmp may not carry modified locals back
  volatile bool too_large = false;
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
    if (too_large) return fail(detail, TP_ERR_INVALID_ARGUMENT, "png: '%s': %s", source, local.text);
    return fail(detail, TP_ERR_PARSE, "png: '%s': %s", source, local.text[0] ? local.text : "corrupt data");
  }
  attach(png);
  png_set_sig_bytes(png, 8);
  png_set_user_limits(png, 0x7fffffffu, 0x7fffffffu);  // PNG's own maximum: the check below says more
  png_read_info(png, info);
  // the declared size, before anything that size is allocated
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  if (w > limits.max_width || h > limits.max_height || uint64_t(w) * h > limits.max_pixels) {
    std::snprintf(local.text, ErrorDetail::kCapacity, "declares %ux%u pixels, more than this reader takes (%ux%u, %llu pixels)",
                  unsigned(w), unsigned(h), unsigned(limits.max_width), unsigned(limits.max_height),
                  (unsigned long long)limits.max_pixels);
    too_large = true;
    png_longjmp(png, 1);
  }
  const int color = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  if (color == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (depth == 16) png_set_strip_16(png);
  png_read_update_info(png, info);
  img.width = int(png_get_image_width(png, info));
  img.height = int(png_get_image_height(png, info));
  img.channels = int(png_get_channels(png, info));
  const size_t row_bytes = png_get_rowbytes(png, info);
  if (row_bytes != size_t(img.width) * size_t(img.channels)) {
    png_destroy_read_struct(&png, &info, nullptr);
    return fail(detail, TP_ERR_PARSE, "png: '%s': unsupported pixel layout", source);
  }
  img.pixels.resize(row_bytes * size_t(img.height));
  rows.resize(size_t(img.height));
  for (int y = 0; y < img.height; ++y) rows[size_t(y)] = img.pixels.data() + size_t(y) * row_bytes;
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  *out = std::move(img);
  return TP_OK;
}

}  // namespace

Status read_png(const std::string& path, Image8* out, ErrorDetail* detail, const PngLimits& limits) {
  std::unique_ptr<FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) return fail(detail, TP_ERR_IO, "png: cannot open '%s'", path.c_str());
  uint8_t sig[8];
  if (std::fread(sig, 1, 8, f.get()) != 8 || png_sig_cmp(sig, 0, 8) != 0)
    return fail(detail, TP_ERR_PARSE, "png: '%s' is not a PNG file", path.c_str());
  return decode([&](png_structp png) { png_init_io(png, f.get()); }, path.c_str(), limits, out, detail);
}

Status decode_png(const uint8_t* data, std::size_t size, Image8* out, ErrorDetail* detail, const PngLimits& limits,
                  const char* source) {
  if (data == nullptr || size < 8 || png_sig_cmp(data, 0, 8) != 0)
    return fail(detail, TP_ERR_PARSE, "png: '%s' is not a PNG file", source);
  MemoryInput in{data, size, 8};
  return decode([&](png_structp png) { png_set_read_fn(png, &in, read_memory); }, source, limits, out, detail);
}

}  // namespace tp::sim
