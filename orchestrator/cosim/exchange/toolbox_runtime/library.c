/*
 * Basic DLL/SO loading functions.
 */

#ifdef _WIN32
#   include <windows.h>
#   include <imagehlp.h>
#   include <stdio.h>
#   include <string.h>
#else
#   include <dlfcn.h>
#   include <unistd.h> 
#endif

#include "hash.h"
#include "library.h"
#include "logger.h"

/*
 * Shared library loading/unloading and diagnosing.
 */

#ifdef _WIN32
typedef enum {
    LIBRARY_DLL_NOT_FOUND,
    LIBRARY_DLL_MISSING_DEPENDENCIES,
    LIBRARY_DLL_OK
} libray_status_t;

static libray_status_t* libray_analyse(const logger_t *logger, hash_t* dll_db, const char* filename);
#endif

void *library_symbol(library_t library, const char *symbol_name) {
#ifdef _WIN32
    return (void *)GetProcAddress(library, symbol_name);
#else
    return dlsym(library, symbol_name);
#endif
}


static void library_load_error(const logger_t *logger, const char* library_filename) {
#ifdef _WIN32
    hash_t* dll_db = hash_new();
    libray_analyse(logger, dll_db, library_filename);
    hash_free(dll_db);
#else
    LOGGER_ERROR("dlopen Error: %s", dlerror());
#endif
    LOGGER_ERROR("Cannot load `%s'", library_filename);

    return; /* Never reached */
}


library_t library_load(const logger_t *logger, const char* library_filename) {
    library_t handle;
#ifdef _WIN32
    /* Dependencies are searched first in the directory of the DLL */
    handle = LoadLibraryExA(library_filename, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
#else
    handle = dlopen(library_filename, RTLD_LAZY);	/* RTLD_LOCAL can lead to failure */
#endif
    if (!handle)
        library_load_error(logger, library_filename);

    return handle;
}


int library_unload(library_t library) {
    if (library) {
#ifdef _WIN32
        return FreeLibrary(library) ? 0 : -1;
#else
        return dlclose(library);
#endif
    }
    return 0; /* nothing to unload */
}

/*----------------------------------------------------------------------------
                  D E P E N D E N C I E S   A N A L Y S I S
----------------------------------------------------------------------------*/
/*
 * see: https://stackoverflow.com/questions/597260/how-to-determine-a-windows-executables-dll-dependencies-programmatically
 */
#ifdef _WIN32
static PIMAGE_SECTION_HEADER GetEnclosingSectionHeader(DWORD rva, PIMAGE_NT_HEADERS pNTHeader) {
    PIMAGE_SECTION_HEADER section = IMAGE_FIRST_SECTION(pNTHeader);
    unsigned i;

    for (i = 0; i < pNTHeader->FileHeader.NumberOfSections; i++, section++)
    {
        // This 3 line idiocy is because Watcom's linker actually sets the
        // Misc.VirtualSize field to 0.  (!!! - Retards....!!!)
        DWORD size = section->Misc.VirtualSize;
        if (0 == size)
            size = section->SizeOfRawData;

        // Is the RVA within this section?
        if ((rva >= section->VirtualAddress) &&
            (rva < (section->VirtualAddress + size)))
            return section;
    }

    return 0;
}


static LPVOID GetPtrFromRVA(DWORD rva, PIMAGE_NT_HEADERS pNTHeader, PBYTE imageBase) {
    PIMAGE_SECTION_HEADER pSectionHdr;
    INT delta;

    pSectionHdr = GetEnclosingSectionHeader(rva, pNTHeader);
    if (!pSectionHdr)
        return 0;

    delta = (INT)(pSectionHdr->VirtualAddress - pSectionHdr->PointerToRawData);
    return (PVOID)(imageBase + rva - delta);
}


static const char *libray_last_separator(const char *filename) {
    const char *backslash = strrchr(filename, '\\');
    const char *slash = strrchr(filename, '/');

    if (!backslash)
        return slash;
    if (!slash)
        return backslash;
    return (backslash > slash) ? backslash : slash;
}


static libray_status_t* libray_try_load(const char* filename) {
    libray_status_t* status = malloc(sizeof(*status));
    /* A bare DLL name is searched with the standard search order: the flag requires a path */
    const DWORD flags = libray_last_separator(filename) ? LOAD_WITH_ALTERED_SEARCH_PATH : 0;

    HINSTANCE handle = LoadLibraryExA(filename, NULL, DONT_RESOLVE_DLL_REFERENCES);
    if (handle) {
        FreeLibrary(handle);

        handle = LoadLibraryExA(filename, NULL, flags);
        if (handle) {
            FreeLibrary(handle);
            *status = LIBRARY_DLL_OK;
        }
        else {
            *status = LIBRARY_DLL_MISSING_DEPENDENCIES;
        }
    }
    else {
        *status = LIBRARY_DLL_NOT_FOUND;
    }
    return status;
}


static void libray_log_status(const logger_t *logger, const char* filename, libray_status_t* status) {
    switch (*status) {
    case LIBRARY_DLL_OK:
        LOGGER_WARNING("DLL `%s' is found.", filename);
        break;
    case LIBRARY_DLL_NOT_FOUND:
        LOGGER_WARNING("DLL `%s' is not found.", filename);
        break;
    case LIBRARY_DLL_MISSING_DEPENDENCIES:
        LOGGER_WARNING("DLL `%s' has missing dependencies.", filename);
        break;
    }
}


/*
 * The dependencies of a DLL are searched first in its directory, as library_load() does:
 * return the path of the dependency in this directory if it exists, its bare name otherwise.
 */
static const char *libray_dependency_path(char *path, size_t size, const char *filename, const char *dll_filename) {
    const char *separator = libray_last_separator(filename);

    if (separator) {
        const int dir_len = (int)(separator - filename);
        const int len = snprintf(path, size, "%.*s\\%s", dir_len, filename, dll_filename);
        if (len > 0 && (size_t)len < size) {
            const DWORD attributes = GetFileAttributesA(path);
            if (attributes != INVALID_FILE_ATTRIBUTES && !(attributes & FILE_ATTRIBUTE_DIRECTORY))
                return path;
        }
    }

    return dll_filename;
}


static void libray_analyse_deeply(const logger_t *logger, hash_t* dll_db, const char* filename) {
    char dependency_path[MAX_PATH];
    PLOADED_IMAGE image = ImageLoad(filename, NULL);
    if (!image) {
        LOGGER_ERROR("Cannot ImageLoad(%s)", filename);
    }
    else {
        if (image->FileHeader->OptionalHeader.NumberOfRvaAndSizes >= 2) {
            PIMAGE_IMPORT_DESCRIPTOR importDesc =
                (PIMAGE_IMPORT_DESCRIPTOR)GetPtrFromRVA(
                    image->FileHeader->OptionalHeader.DataDirectory[1].VirtualAddress,
                    image->FileHeader, image->MappedAddress);
            while (1) {
                // See if we've reached an empty IMAGE_IMPORT_DESCRIPTOR
                if ((importDesc->TimeDateStamp == 0) && (importDesc->Name == 0))
                    break;
                const char* dll_filename = GetPtrFromRVA(importDesc->Name, image->FileHeader, image->MappedAddress);
                libray_analyse(logger, dll_db,
                               libray_dependency_path(dependency_path, sizeof(dependency_path), filename, dll_filename));
                importDesc++;
            }
        }
        ImageUnload(image);
    }
    return;
}


static libray_status_t* libray_analyse_really(const logger_t *logger, hash_t* dll_db, const char* filename) {
    libray_status_t* status = libray_try_load(filename);
    hash_set_value(dll_db, strdup(filename), status);
    if (*status == LIBRARY_DLL_MISSING_DEPENDENCIES)
        libray_analyse_deeply(logger, dll_db, filename);

    libray_log_status(logger, filename, status);

    return status;
}


static libray_status_t* libray_analyse(const logger_t *logger, hash_t* dll_db, const char* filename) {
    libray_status_t* status;

    status = hash_get_value(dll_db, filename);
    if (!status)
        status = libray_analyse_really(logger, dll_db, filename);

    return status;
}
#endif /* _WIN32 */
