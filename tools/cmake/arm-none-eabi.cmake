# Cross build for Cortex-M4F bare metal with Debian's gcc-arm-none-eabi and newlib (the firmware
# test, tests/firmware): no operating system, so no threads or files (TOPOPLAN_BARE_METAL,
# include/topoplan/core/platform.h), no exceptions, no RTTI; semihosting (librdimon) for stdout
# and the exit status. The programs run under qemu-system-arm on the MPS2 AN386 board model.
#   cmake -S tests/firmware -B build-cortexm --toolchain $PWD/tools/cmake/arm-none-eabi.cmake
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR cortex-m4)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
# a bare-metal compiler cannot link a test program without a linker script
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
# the runtime's C API has int-sized enums (status.h checks it): not the bare-metal ABI's short ones
set(TOPOPLAN_CORTEXM_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -fno-short-enums -ffunction-sections -fdata-sections")
set(CMAKE_C_FLAGS_INIT "${TOPOPLAN_CORTEXM_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "${TOPOPLAN_CORTEXM_FLAGS} -fno-exceptions -fno-rtti")
# (newlib's objects have short enums: the linker's warning about the mix is about them only)
set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=rdimon.specs -nostartfiles -Wl,--gc-sections -Wl,--no-enum-size-warning")
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none
    -semihosting-config enable=on,target=native -kernel)
