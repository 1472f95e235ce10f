#ifndef VERSION_H
#   define VERSION_H

/* adaptive-suspension: cmake writes this file from git in the toolbox; here the sdist's version and the patch */
#define VERSION_TAG		"V2.0+adaptive-suspension.1"

#endif
