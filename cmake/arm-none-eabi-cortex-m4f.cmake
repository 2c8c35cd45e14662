# flatrate — CMake toolchain file for a bare-metal Cortex-M4F with Debian's arm-none-eabi-gcc
# (gcc-arm-none-eabi, libnewlib-arm-none-eabi, libstdc++-arm-none-eabi-newlib; scripts/install-deps).
#   cmake -S firmware -B build-fw-m4 -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake
# The flags and why each is there: docs/embedded.md, "Flags".
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy)
set(CMAKE_SIZE arm-none-eabi-size)
# No host program can run: let CMake's compiler checks build a static library instead.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# The core: Cortex-M4 with the single-precision FPU (FPv4-SP, 16 double registers), hard-float ABI.
set(FLATRATE_M4F_ARCH "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(CMAKE_C_FLAGS_INIT "${FLATRATE_M4F_ARCH} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT "${FLATRATE_M4F_ARCH} -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti")
set(CMAKE_ASM_FLAGS_INIT "${FLATRATE_M4F_ARCH}")
# newlib-nano (smaller printf/malloc), no host syscalls beyond the stubs the program defines.
set(CMAKE_EXE_LINKER_FLAGS_INIT "${FLATRATE_M4F_ARCH} --specs=nano.specs --specs=nosys.specs -nostartfiles -Wl,--gc-sections")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
