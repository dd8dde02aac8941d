// STAND-IN, not Greiman's SdFat: the few SdFat 2.x calls teensy/sd_card.h makes (the
// library Teensyduino ships for the Teensy 4.1's built-in SDIO slot), so the Teensy layer
// compiles and links on the host. Signatures follow SdFat 2.2; every body behaves as an
// empty slot (begin() fails), which is what the stand-in run exercises.
#pragma once

#include <fcntl.h>

#include <cstddef>
#include <cstdint>

typedef int oflag_t;
#define FIFO_SDIO 0

class SdioConfig {
 public:
    explicit SdioConfig(uint8_t options) : options_(options) {}
    uint8_t options() const { return options_; }

 private:
    uint8_t options_;
};

class SdCard {
 public:
    bool isBusy() { return false; }
    uint32_t sectorCount() { return 0; }
    uint8_t errorCode() const { return 1; }
};

class FsFile {
 public:
    bool open(const char*, oflag_t = O_RDONLY) { return false; }
    bool openNext(FsFile*, oflag_t = O_RDONLY) { return false; }
    bool isOpen() const { return false; }
    bool isDir() const { return false; }
    size_t getName(char* name, size_t len) {
        if (len) name[0] = '\0';
        return 0;
    }
    uint64_t fileSize() const { return 0; }
    bool seekSet(uint64_t) { return false; }
    int read(void*, size_t) { return -1; }
    size_t write(const void*, size_t) { return 0; }
    bool sync() { return false; }
    bool close() { return true; }
    bool getWriteError() const { return true; }
    explicit operator bool() const { return isOpen(); }
};

class SdFs {
 public:
    bool begin(SdioConfig) { return false; }
    SdCard* card() { return &card_; }
    bool exists(const char*) { return false; }
    bool mkdir(const char*, bool = true) { return false; }
    bool remove(const char*) { return false; }
    FsFile open(const char*, oflag_t = O_RDONLY) { return FsFile(); }
    int32_t freeClusterCount() { return 0; }
    uint32_t bytesPerCluster() const { return 512; }

 private:
    SdCard card_;
};
