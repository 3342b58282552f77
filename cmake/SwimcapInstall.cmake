# Install layout and the Debian package (h11-deploy). Included from the top-level
# CMakeLists.txt just before swimcap_finalize().
#
#   cmake --install build/release --prefix /usr           # onto this machine
#   DESTDIR=/tmp/root cmake --install build/release --prefix /usr
#   ninja -C build/release package  (or `make package`)   # build/release/swimcap_<ver>_<arch>.deb
#
# Layout (prefix /usr):
#   bin/swimcap-server swimcap-client swimcapctl swimcap-process swimcap-sim   (those built)
#   lib/systemd/system/swimcap-{server,client}.service      lib/sysusers.d/swimcap.conf
#   lib/sysctl.d/60-swimcap.conf    lib/udev/rules.d/70-swimcap-cameras.rules
#   share/swimcap/web/              operator console page (--console-web-root in the unit)
#   share/swimcap/config/           config examples (postinst copies them to /etc/swimcap/)
#   share/swimcap/chrony/           chrony examples for server and nodes
#   share/doc/swimcap/              deployment.md and the other user guide pages
if(SWIMCAP_FUZZ_ONLY)
  return()
endif()
include(GNUInstallDirs)

set(SWIMCAP_INSTALLED_PROGRAMS "")
foreach(program swimcap-server swimcap-client swimcapctl swimcap-process swimcap-sim swimcap-preflight)
  if(TARGET ${program})
    # OPTIONAL: installing from a tree where only some daemons were built (ninja <target>)
    # copies those and skips the rest instead of failing.
    install(TARGETS ${program} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT swimcap OPTIONAL)
    list(APPEND SWIMCAP_INSTALLED_PROGRAMS ${program})
  endif()
endforeach()

# systemd and friends live under /usr/lib (not lib64/multiarch) on Debian.
install(FILES deploy/systemd/swimcap-server.service deploy/systemd/swimcap-client.service
        DESTINATION lib/systemd/system COMPONENT swimcap)
install(FILES deploy/systemd/swimcap.sysusers.conf DESTINATION lib/sysusers.d
        RENAME swimcap.conf COMPONENT swimcap)
install(FILES deploy/sysctl.d/60-swimcap.conf DESTINATION lib/sysctl.d COMPONENT swimcap)
install(FILES deploy/udev/70-swimcap-cameras.rules DESTINATION lib/udev/rules.d COMPONENT swimcap)
file(GLOB SWIMCAP_CONFIG_EXAMPLES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/deploy/config/*.example.*)
install(FILES ${SWIMCAP_CONFIG_EXAMPLES} DESTINATION ${CMAKE_INSTALL_DATADIR}/swimcap/config COMPONENT swimcap)
install(DIRECTORY deploy/chrony/ DESTINATION ${CMAKE_INSTALL_DATADIR}/swimcap/chrony COMPONENT swimcap)
install(DIRECTORY deploy/rigs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/swimcap/rigs COMPONENT swimcap)
if(EXISTS ${PROJECT_SOURCE_DIR}/server/web)
  install(DIRECTORY server/web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/swimcap/web COMPONENT swimcap)
endif()
file(GLOB SWIMCAP_DOC_PAGES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${SWIMCAP_DOC_PAGES} README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT swimcap)

# ---- CPack: one Debian package -------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME swimcap)
set(CPACK_PACKAGE_VENDOR "swimcap")
set(CPACK_PACKAGE_CONTACT "swimcap maintainers <swimcap@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_PACKAGE_FILE_NAME "swimcap_${PROJECT_VERSION}")  # arch appended below
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)                   # swimcap_<ver>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# Runtime libraries found by dpkg-shlibdeps (dpkg-dev) from the installed binaries ...
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Stripped, as Debian ships binaries: the build trees keep the line tables for backtraces.
set(CPACK_STRIP_FILES ON)
# ... plus what the daemons use but do not link: ffprobe for checks, chrony for the clock,
# systemd for the units, sysusers and udev rules.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd, adduser")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "chrony, ffmpeg, aravis-tools, rsync")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/deploy/debian/postinst ${PROJECT_SOURCE_DIR}/deploy/debian/prerm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
