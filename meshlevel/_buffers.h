/* Buffer checks and releases shared by meshlevel's C extensions (include after Python.h). */
#ifndef MESHLEVEL_BUFFERS_H
#define MESHLEVEL_BUFFERS_H

#include <stdarg.h>

/* -1 with a ValueError set when the buffer holds fewer than n bytes, else 0. */
static inline int check_len(Py_buffer *b, Py_ssize_t n, const char *what)
{
    if (b->len < n) {
        PyErr_Format(PyExc_ValueError, "%s: buffer of %zd bytes, need %zd", what, b->len, n);
        return -1;
    }
    return 0;
}

/* PyBuffer_Release of each of the n buffers that follow. */
static inline void release_buffers(int n, ...)
{
    va_list ap;
    va_start(ap, n);
    for (int i = 0; i < n; i++) PyBuffer_Release(va_arg(ap, Py_buffer *));
    va_end(ap);
}
#endif
