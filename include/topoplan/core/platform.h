// What the build's platform offers the runtime. A hosted build (Linux, the default) has threads,
// files and exceptions; a bare-metal build (TOPOPLAN_BARE_METAL, the Cortex-M firmware of
// tests/firmware) has none of the first two, and is compiled without exceptions:
//   TP_HAS_THREADS     WorkerPool starts threads; without, a pool runs every job on the caller and
//                      refuses more than one thread
//   TP_HAS_FILES       WeightFile::open and WeightWriter::write reach a file system; without, they
//                      return TP_ERR_UNSUPPORTED and models load from buffers (flash)
//   TP_HAS_EXCEPTIONS  the C API turns std::bad_alloc at init into TP_ERR_OUT_OF_MEMORY; without,
//                      a failed allocation at init ends in the toolchain's abort()
#pragma once

#if defined(TOPOPLAN_BARE_METAL)
#define TP_HAS_THREADS 0
#define TP_HAS_FILES 0
#else
#define TP_HAS_THREADS 1
#define TP_HAS_FILES 1
#endif

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS)
#define TP_HAS_EXCEPTIONS 1
#else
#define TP_HAS_EXCEPTIONS 0
#endif
