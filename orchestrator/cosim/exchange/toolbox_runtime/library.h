#ifndef LIBRARY_H
#define LIBRARY_H

#	ifdef __cplusplus
extern "C" {
#	endif

#ifdef _WIN32
#	include <Windows.h>
#endif

/*----------------------------------------------------------------------------
                              L I B R A R Y _ T
----------------------------------------------------------------------------*/

#ifdef _WIN32
typedef HINSTANCE library_t;
#else
typedef void* library_t;
#endif


/*----------------------------------------------------------------------------
                             P R O T O T Y P E S
----------------------------------------------------------------------------*/

extern void* library_symbol(library_t library, const char *symbol_name);
struct logger_s;
extern library_t library_load(const struct logger_s *logger, const char* library_filename);
extern int library_unload(library_t library);

#	ifdef __cplusplus
}
#	endif
#endif
