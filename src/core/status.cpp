#include <cstdio>

#include "topoplan/core/error.h"

extern "C" const char* tp_status_string(tp_status status) {
  switch (tp::enum_value(status)) {  // any int from C (9999 is "unknown"), never loaded as the enum
    case TP_OK: return "ok";
    case TP_ERR_NULL_ARGUMENT: return "a required pointer argument is NULL";
    case TP_ERR_INVALID_ARGUMENT: return "an argument is outside its documented range";
    case TP_ERR_OUT_OF_RANGE: return "node index out of range";
    case TP_ERR_NOT_FINITE: return "a value is NaN or infinite";
    case TP_ERR_PROBABILITY_RANGE: return "an edge probability is outside [0, 1]";
    case TP_ERR_SIZE_MISMATCH: return "a vector or buffer has the wrong length";
    case TP_ERR_CAPACITY: return "capacity exceeded";
    case TP_ERR_BUFFER_TOO_SMALL: return "caller-provided memory is too small";
    case TP_ERR_OUT_OF_MEMORY: return "out of memory";
    case TP_ERR_WRONG_MODEL_KIND: return "the weights are for a different model kind";
    case TP_ERR_NO_PATH: return "no path to the target";
    case TP_ERR_EMPTY_MAP: return "the map has no nodes";
    case TP_ERR_IO: return "input/output error";
    case TP_ERR_UNSUPPORTED: return "not supported by this build";
    case TP_ERR_FILE_TRUNCATED: return "weight file truncated";
    case TP_ERR_BAD_MAGIC: return "not a topoplan weight file (bad magic)";
    case TP_ERR_BAD_VERSION: return "unsupported weight file version";
    case TP_ERR_BAD_HEADER: return "inconsistent weight file header";
    case TP_ERR_BAD_CHECKSUM: return "weight file checksum mismatch";
    case TP_ERR_SIZE_OVERFLOW: return "a size in the weight file overflows";
    case TP_ERR_BAD_OFFSET: return "tensor data lies outside the file";
    case TP_ERR_MISALIGNED: return "tensor data is not 64-byte aligned";
    case TP_ERR_OVERLAP: return "two tensors overlap";
    case TP_ERR_BAD_DTYPE: return "unknown or disallowed tensor dtype";
    case TP_ERR_BAD_NAME: return "tensor name empty, unterminated or duplicated";
    case TP_ERR_MISSING_TENSOR: return "a tensor required by the model is missing";
    case TP_ERR_UNEXPECTED_TENSOR: return "a tensor not used by the model is present";
    case TP_ERR_BAD_SHAPE: return "a tensor has the wrong shape";
    case TP_ERR_BAD_HYPERPARAMETER: return "a hyper-parameter is missing or out of range";
    case TP_ERR_BAD_QUANTIZATION: return "inconsistent quantization parameters";
    case TP_ERR_PARSE: return "input could not be parsed";
    case TP_ERR_STATE_MISMATCH: return "state does not belong to this model";
    case TP_ERR_MODEL_INPUT: return "the model reads an input the caller did not supply";
    case TP_STATUS_COUNT_: break;
  }
  return "unknown status code";
}

namespace tp {

Status fail(ErrorDetail* detail, Status status, const char* format, ...) {
  if (detail != nullptr) {
    va_list args;
    va_start(args, format);
    std::vsnprintf(detail->text, ErrorDetail::kCapacity, format, args);
    va_end(args);
  }
  return status;
}

}  // namespace tp
