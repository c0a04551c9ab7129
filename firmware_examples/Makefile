# eigcal firmware examples. From the top: `make firmware` (after `make cross`), or here:
#   make          the Cortex-M7 firmware (prints its size), its host build, the ECU example
#   make test     host build vs. the firmware under QEMU (when installed): same checksums
# The remap tables come from calib.json through ../build/bin/eigcal-lut into a generated
# header; only the core (../src/core/*.c) is linked, with no C library start-up files.

LUT     ?= ../build/bin/eigcal-lut
OUT     ?= ../build/firmware
CROSS   ?= arm-none-eabi-
HOSTCC  ?= cc
QEMU    ?= qemu-system-arm
MACHINE ?= mps2-an500

WARN := -std=c99 -pedantic -Wall -Wextra -Wshadow -Wstrict-prototypes \
        -Wmissing-prototypes -Wdouble-promotion -Werror
INC  := -I$(OUT) -I. -I../include -I../src
MCU  := -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard
CORE := $(sort $(wildcard ../src/core/*.c))
HDR  := $(OUT)/lut_cam.h
# The core of the two host programs: its sources, or an archive of them built already
# (tests/e2e/firmware.sh under EIGCAL_QUICK: ../build/lib/libeigcal.a).
HOST_CORE ?= $(CORE)

FW_SRC   := rectify.c frame.c semihost.c startup.c
HOST_SRC := rectify.c frame.c host_io.c
ECU_SRC  := ecu_rectify.c frame.c

.PHONY: all test clean
all: $(OUT)/rectify-m7.elf $(OUT)/rectify-host $(OUT)/ecu_rectify
	@echo "firmware $(OUT)/rectify-m7.elf (Cortex-M7, fpv5-d16, -Os):"
	@$(CROSS)size $(OUT)/rectify-m7.elf

# The header first: mesh tables (16 px) with span masks, two views of the calibration.
$(HDR): calib.json $(LUT)
	@mkdir -p $(OUT)
	$(LUT) calib.json --view front,left --fov 100 --format mesh --mesh-log2 4 \
	  --mask spans --name cam -o $@

$(LUT):
	$(MAKE) -C .. build/bin/eigcal-lut

$(OUT)/rectify-m7.elf: $(FW_SRC) $(CORE) frame.h fw_io.h cortex-m7.ld $(HDR)
	$(CROSS)gcc $(MCU) $(WARN) -Os -g -ffunction-sections -fdata-sections $(INC) \
	  -nostartfiles -T cortex-m7.ld -Wl,--gc-sections -Wl,-Map=$(OUT)/rectify-m7.map \
	  --specs=nano.specs --specs=nosys.specs -o $@ $(FW_SRC) $(CORE) -lm

$(OUT)/rectify-host: $(HOST_SRC) $(HOST_CORE) frame.h fw_io.h $(HDR)
	$(HOSTCC) $(WARN) -O2 -g $(INC) -o $@ $(HOST_SRC) $(HOST_CORE) -lm

$(OUT)/ecu_rectify: $(ECU_SRC) $(HOST_CORE) frame.h $(HDR)
	$(HOSTCC) $(WARN) -D_POSIX_C_SOURCE=200809L -O2 -g $(INC) -o $@ $(ECU_SRC) $(HOST_CORE) -lm

# The firmware under QEMU (an MPS2 board, semihosting) against the host build.
test: all
	@$(OUT)/rectify-host > $(OUT)/host.txt
	@cat $(OUT)/host.txt
	@if command -v $(QEMU) > /dev/null 2>&1; then \
	  rm -f $(OUT)/target.txt; \
	  timeout 120 $(QEMU) -machine $(MACHINE) -nographic -monitor none -serial none \
	    -chardev file,id=semi,path=$(OUT)/target.txt \
	    -semihosting-config enable=on,target=native,chardev=semi \
	    -kernel $(OUT)/rectify-m7.elf \
	    || { echo "firmware: QEMU run failed"; cat $(OUT)/target.txt; exit 1; }; \
	  cat $(OUT)/target.txt; \
	  if cmp -s $(OUT)/host.txt $(OUT)/target.txt; then \
	    echo "firmware: target (QEMU $(MACHINE)) and host checksums agree"; \
	  else echo "firmware: target and host outputs differ"; exit 1; fi; \
	else echo "firmware: $(QEMU) not installed: only the host build was run"; fi

clean:
	rm -f $(OUT)/rectify-m7.elf $(OUT)/rectify-m7.map $(OUT)/rectify-host \
	  $(OUT)/ecu_rectify $(HDR) $(OUT)/host.txt $(OUT)/target.txt
