/* The pythonfmu envelope, part 2: the resource location a host hands fmi2Instantiate, decoded and
 * checked to be this FMU's own folder before pythonfmu (which crashes on unusual forms) sees it.
 * Included by wrapper.c. */

/* ------------------------------------------------------------------------- */
/* the resource location                                                      */

static int rc_hex(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local folder an fmuResourceLocation names (RFC 8089 file URI or an absolute path).
   0 and the decoded path in out; else -1 and the reason in why. */
static int rc_decode_location(const char *uri, char *out, size_t n, char *why, size_t wn)
{
    const char *p;
    int decode = 1;
    if (strncasecmp(uri, "file:", 5) == 0) {
        p = uri + 5;
        if (p[0] == '/' && p[1] == '/') { /* file://authority/path */
            const char *auth = p + 2, *end = strchr(auth, '/');
            size_t alen = end ? (size_t)(end - auth) : strlen(auth);
            if (!(alen == 0 || (alen == 9 && strncasecmp(auth, "localhost", 9) == 0))) {
                snprintf(why, wn, "the host '%.*s' of the file URI is not this machine (use file:///path, "
                         "file:/path or file://localhost/path)", (int)(alen > 200 ? 200 : alen), auth);
                return -1;
            }
            if (end == NULL) {
                snprintf(why, wn, "the file URI names no path");
                return -1;
            }
            p = end;
        }
        if (p[0] != '/') {
            snprintf(why, wn, "the file URI has a relative path (an absolute one is needed)");
            return -1;
        }
    } else if (uri[0] == '/') {
        p = uri; /* a plain absolute path, as some hosts pass: taken literally */
        decode = 0;
    } else {
        const char *colon = strchr(uri, ':');
        if (colon != NULL && colon > uri && (size_t)(colon - uri) < 32)
            snprintf(why, wn, "the URI scheme '%.*s' is not supported (only file: URIs of a local folder)",
                     (int)(colon - uri), uri);
        else
            snprintf(why, wn, "it is neither a file: URI nor an absolute path");
        return -1;
    }
    size_t o = 0;
    for (; *p; p++) {
        unsigned char ch = (unsigned char)*p;
        if (decode && (ch == '?' || ch == '#')) {
            snprintf(why, wn, "the file URI has a query or fragment ('%c'); a '%c' in a folder name must be "
                     "written %%%02X", ch, ch, ch);
            return -1;
        }
        if (decode && ch == '%') {
            int hi = rc_hex((unsigned char)p[1]), lo = hi < 0 ? -1 : rc_hex((unsigned char)p[2]);
            if (hi < 0 || lo < 0) {
                snprintf(why, wn, "'%%' not followed by two hex digits");
                return -1;
            }
            ch = (unsigned char)(hi * 16 + lo);
            if (ch == 0) {
                snprintf(why, wn, "it contains %%00 (a NUL byte)");
                return -1;
            }
            p += 2;
        }
        if (o + 1 >= n) {
            snprintf(why, wn, "the path is longer than %zu bytes", n - 1);
            return -1;
        }
        out[o++] = (char)ch;
    }
    while (o > 1 && out[o - 1] == '/') o--;
    out[o] = '\0';
    if (!rc_valid_utf8((const unsigned char *)out)) {
        snprintf(why, wn, "the decoded path is not valid UTF-8");
        return -1;
    }
    if (strstr(out, "%20") != NULL) {
        snprintf(why, wn, "the folder name contains the characters '%%20', which pythonfmu reads as a space");
        return -1;
    }
    return 0;
}

/* 0 if folder is this FMU's resources folder with the entry script intact; else -1 and why. */
static int rc_check_resources(const char *folder, char *why, size_t wn)
{
    struct stat st;
    if (stat(folder, &st) != 0) {
        snprintf(why, wn, "the folder %s: %s", folder, strerror(errno));
        return -1;
    }
    if (!S_ISDIR(st.st_mode)) {
        snprintf(why, wn, "%s is not a folder", folder);
        return -1;
    }
    char path[PATH_MAX + 64], line[256] = "";
    snprintf(path, sizeof path, "%s/slavemodule.txt", folder);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        snprintf(path, sizeof path, "%s/resources/slavemodule.txt", folder);
        snprintf(why, wn, "%s is not the resources folder of this FMU (no slavemodule.txt%s)", folder,
                 access(path, F_OK) == 0 ? "; it looks like the FMU's top folder: pass <top>/resources" : "");
        return -1;
    }
    size_t got = fread(line, 1, sizeof line - 1, f);
    fclose(f);
    line[got] = '\0';
    line[strcspn(line, "\r\n")] = '\0';
    if (strcmp(line, RC_ENTRY_MODULE) != 0) {
        snprintf(why, wn, "%s belongs to another FMU (slavemodule.txt names '%.100s', this FMU is '%s')",
                 folder, line, RC_ENTRY_MODULE);
        return -1;
    }
    snprintf(path, sizeof path, "%s/" RC_ENTRY_MODULE ".py", folder);
    f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(why, wn, "cannot read the FMU's entry script %s: %s", path, strerror(errno));
        return -1;
    }
    unsigned char buf[4096];
    uint64_t h = RC_FNV_START;
    size_t k;
    while ((k = fread(buf, 1, sizeof buf, f)) > 0) h = rc_fnv1a(h, buf, k);
    fclose(f);
    if (h != RC_ENTRY_HASH) {
        snprintf(why, wn, "the FMU's entry script %s was modified (checksum mismatch)", path);
        return -1;
    }
    return 0;
}
