#include <cstring>

#include "test.h"

namespace t {
Case*& registry() {
    static Case* head = nullptr;
    return head;
}
int& failures() {
    static int n = 0;
    return n;
}
}  // namespace t

// usage: vtvl_host_tests [name-prefix]   (e.g. "nmea_" runs the NMEA cases)
int main(int argc, char** argv) {
    const char* prefix = argc > 1 ? argv[1] : "";
    int passed = 0, failed = 0;
    // The registry is a stack; collect and run in declaration order for readable output.
    t::Case* cases[512];
    int n = 0;
    for (t::Case* c = t::registry(); c != nullptr && n < 512; c = c->next) cases[n++] = c;
    for (int i = n - 1; i >= 0; --i) {
        t::Case* c = cases[i];
        if (std::strncmp(c->name, prefix, std::strlen(prefix)) != 0) continue;
        const int before = t::failures();
        c->fn();
        if (t::failures() == before) {
            std::printf("PASS %s\n", c->name);
            ++passed;
        } else {
            std::printf("FAIL %s\n", c->name);
            ++failed;
        }
    }
    std::printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 && passed > 0 ? 0 : 1;
}
