/* topoplan status codes: one list shared by the C API and the C++ runtime.
 * C-compatible on purpose: capi/topoplan.h includes this header, and the C++ code uses the
 * same tp_status values, so there is one status type in the whole project. */
#ifndef TOPOPLAN_CORE_STATUS_H
#define TOPOPLAN_CORE_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

/* Codes are stable: new codes are appended, existing values never change. */
typedef enum tp_status {
  TP_OK = 0,
  /* generic argument errors */
  TP_ERR_NULL_ARGUMENT = 1,      /* a required pointer is NULL */
  TP_ERR_INVALID_ARGUMENT = 2,   /* an argument is outside its documented range */
  TP_ERR_OUT_OF_RANGE = 3,       /* a node index is not a node of the map */
  TP_ERR_NOT_FINITE = 4,         /* a NaN or infinity where a finite number is required */
  TP_ERR_PROBABILITY_RANGE = 5,  /* an edge probability outside [0, 1] */
  TP_ERR_SIZE_MISMATCH = 6,      /* a vector or buffer has the wrong length */
  TP_ERR_CAPACITY = 7,           /* the map or a buffer is full */
  TP_ERR_BUFFER_TOO_SMALL = 8,   /* caller memory smaller than required */
  TP_ERR_OUT_OF_MEMORY = 9,      /* an allocation failed (only at init time) */
  TP_ERR_WRONG_MODEL_KIND = 10,  /* e.g. a policy weight file given where a planner is needed */
  TP_ERR_NO_PATH = 11,           /* the target cannot be reached from the source */
  TP_ERR_EMPTY_MAP = 12,         /* the operation needs at least one node */
  TP_ERR_IO = 13,                /* a file could not be opened, read, mapped or written */
  TP_ERR_UNSUPPORTED = 14,       /* a valid request this build cannot serve */
  /* weight file (.tpw / .safetensors) errors: one per way a file can be wrong */
  TP_ERR_FILE_TRUNCATED = 20,    /* shorter than its header or table says */
  TP_ERR_BAD_MAGIC = 21,         /* not a .tpw file */
  TP_ERR_BAD_VERSION = 22,       /* format version this reader does not know */
  TP_ERR_BAD_HEADER = 23,        /* header fields inconsistent (sizes, counts, reserved bytes) */
  TP_ERR_BAD_CHECKSUM = 24,      /* CRC32 mismatch */
  TP_ERR_SIZE_OVERFLOW = 25,     /* a size or shape product overflows */
  TP_ERR_BAD_OFFSET = 26,        /* tensor data out of bounds */
  TP_ERR_MISALIGNED = 27,        /* tensor data not 64-byte aligned */
  TP_ERR_OVERLAP = 28,           /* two tensors share bytes */
  TP_ERR_BAD_DTYPE = 29,         /* unknown dtype or dtype not allowed for the tensor */
  TP_ERR_BAD_NAME = 30,          /* tensor name empty, not terminated or duplicated */
  TP_ERR_MISSING_TENSOR = 31,    /* the model kind needs a tensor the file lacks */
  TP_ERR_UNEXPECTED_TENSOR = 32, /* the file has a tensor the model kind does not use */
  TP_ERR_BAD_SHAPE = 33,         /* a tensor's shape disagrees with the hyper-parameters */
  TP_ERR_BAD_HYPERPARAMETER = 34,/* a hyper-parameter missing or outside its range */
  TP_ERR_BAD_QUANTIZATION = 35,  /* per-channel quantization parameters inconsistent */
  TP_ERR_PARSE = 36,             /* a text input (JSON, URDF, floor plan) could not be parsed */
  TP_ERR_STATE_MISMATCH = 37,    /* a state object used with a model it was not made for */
  TP_STATUS_COUNT_               /* not a code: one past the last */
} tp_status;

/* Static English text for a code; never NULL, never needs freeing. */
const char* tp_status_string(tp_status status);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* TOPOPLAN_CORE_STATUS_H */
