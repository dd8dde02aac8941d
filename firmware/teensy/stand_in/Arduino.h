// STAND-IN, not Teensyduino: the minimal subset of the Arduino/Teensy API that
// firmware/teensy/teensy/ calls, so the Teensy layer compiles and links on the host
// (Teensyduino cannot be installed here). Declarations follow Teensyduino 1.59's
// signatures; the bodies in stand_in.cpp do nothing useful. Add a call here only when
// the Teensy layer starts using it.
#pragma once

#include <cstddef>
#include <cstdint>

#define HIGH 0x1
#define LOW 0x0
#define OUTPUT 0x1
#define INPUT 0x0
#define MSBFIRST 1
#define SERIAL_8E2_RXINV_TXINV 0x3E

uint32_t micros();
uint32_t millis();
void delay(uint32_t ms);
void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t value);
void analogWrite(uint8_t pin, int value);
void analogWriteResolution(unsigned int bits);
void analogWriteFrequency(uint8_t pin, float frequency);

class Stream {
 public:
    int available();
    int read();
    int availableForWrite();
    size_t write(const uint8_t* buf, size_t len);
};

class usb_serial_class : public Stream {
 public:
    void begin(long baud);
};

class HardwareSerial : public Stream {
 public:
    void begin(uint32_t baud, uint16_t format = 0);
};

extern usb_serial_class Serial;
extern HardwareSerial Serial1;
extern HardwareSerial Serial2;
