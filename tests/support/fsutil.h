/*
 * File-system helpers of the suites that need no cmocka (the .c files of tests/support are
 * linked into the bench programs too, which do not link cmocka); tmpdir.h includes this.
 */
#ifndef EIGCAL_TU_FSUTIL_H
#define EIGCAL_TU_FSUTIL_H

/* Remove a folder and everything below it, best effort (never fails the test); symbolic
 * links are removed, not followed. */
void tu_remove_tree(const char *dir);

#endif
