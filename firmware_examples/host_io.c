/* fw_io.h on a hosted system: the same firmware program built for the build machine. */
#include <stdio.h>
#include <stdlib.h>

#include "fw_io.h"

void fw_puts(const char *s)
{
    fputs(s, stdout);
}

void fw_exit(int code)
{
    fflush(stdout);
    exit(code);
}
