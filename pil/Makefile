# PIL harness: make -C pil [BUILD=dir]  (the Python driver builds the same way with gcc directly)
BUILD ?= build
CFLAGS ?= -O2 -g -Wall -Wextra -std=gnu11
SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
SIMAVR_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lm
SRC := qg_pil.c qg_mpu6050.c qg_uart_pty.c

$(BUILD)/qg_pil: $(SRC) qg_mpu6050.h qg_uart_pty.h
	mkdir -p $(BUILD)
	$(CC) $(CFLAGS) $(SIMAVR_CFLAGS) -o $@ $(SRC) $(SIMAVR_LIBS)

clean:
	rm -rf $(BUILD)
.PHONY: clean
