// STAND-IN bodies for the Arduino/Teensy calls declared beside this file, plus a host
// main() that runs setup() once and loop() a few thousand times -- enough to prove the
// Teensy layer links and runs its start-up path (no board: the IMU's WHO_AM_I reads 0,
// so the layer must report it and keep its outputs safe). Not a simulator of the board.
#include <Arduino.h>
#include <EEPROM.h>
#include <SPI.h>
#include <VL53L0X.h>
#include <Wire.h>

#include <chrono>
#include <cstdio>

usb_serial_class Serial;
HardwareSerial Serial1;
HardwareSerial Serial2;
SPIClass SPI;
EEPROMClass EEPROM;
TwoWire Wire;

namespace {
uint8_t g_eeprom[4096];
size_t g_usb_bytes = 0;
int g_analog_writes = 0;
uint64_t g_fake_us = 0;
}  // namespace

uint32_t micros() { return static_cast<uint32_t>(g_fake_us += 50); }
uint32_t millis() { return static_cast<uint32_t>(g_fake_us / 1000); }
void delay(uint32_t ms) { g_fake_us += ms * 1000ull; }
void pinMode(uint8_t, uint8_t) {}
void digitalWrite(uint8_t, uint8_t) {}
void analogWrite(uint8_t, int) { ++g_analog_writes; }
void analogWriteResolution(unsigned int) {}
void analogWriteFrequency(uint8_t, float) {}

int Stream::available() { return 0; }
int Stream::read() { return -1; }
int Stream::availableForWrite() { return 4096; }
size_t Stream::write(const uint8_t*, size_t len) {
    g_usb_bytes += len;
    return len;
}
void usb_serial_class::begin(long) {}
void HardwareSerial::begin(uint32_t, uint16_t) {}

SPISettings::SPISettings(uint32_t, uint8_t, uint8_t) {}
void SPIClass::begin() {}
void SPIClass::beginTransaction(SPISettings) {}
uint8_t SPIClass::transfer(uint8_t) { return 0; }
void SPIClass::endTransaction() {}

uint8_t EEPROMClass::read(int idx) { return g_eeprom[idx]; }
void EEPROMClass::update(int idx, uint8_t val) { g_eeprom[idx] = val; }
uint16_t EEPROMClass::length() { return sizeof(g_eeprom); }

void TwoWire::begin() {}
void TwoWire::setClock(uint32_t) {}

bool VL53L0X::init(bool) { return false; }  // no sensor on the host
void VL53L0X::setTimeout(uint16_t) {}
bool VL53L0X::setMeasurementTimingBudget(uint32_t) { return true; }
void VL53L0X::startContinuous(uint32_t) {}
uint8_t VL53L0X::readReg(uint8_t) { return 0; }
uint16_t VL53L0X::readRangeContinuousMillimeters() { return 65535; }
bool VL53L0X::timeoutOccurred() { return true; }

void setup();
void loop();

int main() {
    for (size_t i = 0; i < sizeof(g_eeprom); ++i) g_eeprom[i] = 0xFF;
    setup();
    for (int i = 0; i < 100000; ++i) loop();  // 5 s of stand-in time
    std::printf("teensy stand-in: usb_bytes=%zu analog_writes=%d\n", g_usb_bytes, g_analog_writes);
    return g_usb_bytes > 0 && g_analog_writes > 0 ? 0 : 1;
}
