/* Buffer-size checks shared by meshlevel's C extensions (include after Python.h). */
#ifndef MESHLEVEL_BUFFERS_H
#define MESHLEVEL_BUFFERS_H

/* -1 with a ValueError set when the buffer holds fewer than n bytes, else 0. */
static int check_len(Py_buffer *b, Py_ssize_t n, const char *what)
{
    if (b->len < n) {
        PyErr_Format(PyExc_ValueError, "%s: buffer of %zd bytes, need %zd", what, b->len, n);
        return -1;
    }
    return 0;
}
#endif
