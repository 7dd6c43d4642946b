/*
 * dynlib.h: load an FMU's binary and look up its functions, on POSIX (dlopen, dlsym,
 * dlclose) and on Windows (LoadLibraryA, GetProcAddress, FreeLibrary), for the C hosts
 * of tests/hosts/c_host (fmu_host.c, loop_host.c) and tests/subpilot/fmi3_host.c: the one
 * place where they differ. tests/hosts/test_wine.py compiles the three hosts with mingw-w64
 * and runs them under wine.
 *
 *   dynlib_open(path)          the library, or NULL (then dynlib_error() says why)
 *   dynlib_symbol(lib, name)   the address of an exported function, or NULL
 *   dynlib_close(lib)          0 on success
 *   dynlib_error()             the last failure, as text (a static buffer on Windows)
 */
#ifndef SUBPILOT_DYNLIB_H
#define SUBPILOT_DYNLIB_H

#include <string.h>

#ifdef _WIN32
#define WIN32_LEAN_AND_MEAN
#include <windows.h>

typedef HMODULE dynlib;

static dynlib dynlib_open(const char *path) { return LoadLibraryA(path); }

static void *dynlib_symbol(dynlib lib, const char *name) {
    FARPROC f = GetProcAddress(lib, name);
    void *p;
    memcpy(&p, &f, sizeof p); /* a function's address as the object pointer the hosts store */
    return p;
}

static int dynlib_close(dynlib lib) { return FreeLibrary(lib) ? 0 : -1; }

static const char *dynlib_error(void) {
    static char text[512];
    DWORD code = GetLastError();
    DWORD n = FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code, 0, text,
                             (DWORD)sizeof text, NULL);
    while (n > 0 && (text[n - 1] == '\n' || text[n - 1] == '\r' || text[n - 1] == ' ')) text[--n] = '\0';
    if (n == 0) snprintf(text, sizeof text, "Windows error %lu", (unsigned long)code);
    return text;
}
#else
#include <dlfcn.h>

typedef void *dynlib;

static dynlib dynlib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }

static void *dynlib_symbol(dynlib lib, const char *name) { return dlsym(lib, name); }

static int dynlib_close(dynlib lib) { return dlclose(lib); }

static const char *dynlib_error(void) {
    const char *e = dlerror();
    return e ? e : "unknown error";
}
#endif

#endif
