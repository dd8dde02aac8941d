// The one newlib hook the image links: _sbrk. The core must not allocate; newlib-nano's
// snprintf carries a malloc path (for streams it never uses here), so the linker wants
// _sbrk. Reaching it at run time means something tried to allocate: the image stops
// with "PIL: heap use" on the UART instead of handing out memory.
#include <cstddef>

#include "board.h"

extern "C" void* _sbrk(ptrdiff_t) { pil::board::panic("PIL: heap use (malloc reached _sbrk)"); }
