# cmake --install and the Debian package (cpack, see README "Package"), GNUInstallDirs layout:
#   bin/palpation, bin/palpation-workstation
#   share/palpation/calib/sim_rig.yaml                  data/calib: the programs find it relative to
#                                                       their executable (pipeline/data_files.h)
#   share/doc/palpation/                                README.md, docs/ (user guide, notes, images)
#   share/applications/palpation-workstation.desktop   menu entry for the workstation
# Nothing else is installed: the libraries are static, the tests and benchmarks stay in the build tree.

install(TARGETS palpation RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET palpation-workstation)
  install(TARGETS palpation-workstation RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${CMAKE_SOURCE_DIR}/data/palpation-workstation.desktop
          DESTINATION ${CMAKE_INSTALL_DATADIR}/applications)
endif()
install(DIRECTORY ${CMAKE_SOURCE_DIR}/data/calib/ DESTINATION ${PALPATION_INSTALL_DATADIR}/calib)
set(PALPATION_INSTALL_DOCDIR "${CMAKE_INSTALL_DATAROOTDIR}/doc/palpation")
install(FILES ${CMAKE_SOURCE_DIR}/README.md DESTINATION ${PALPATION_INSTALL_DOCDIR})
install(DIRECTORY ${CMAKE_SOURCE_DIR}/docs/ DESTINATION ${PALPATION_INSTALL_DOCDIR})

# cpack (in the build folder) -> palpation_<version>_<arch>.deb. Depends comes from
# dpkg-shlibdeps over the two programs (the Debian packages of Qt, OpenCV, yaml-cpp, libusb
# ... that they link); the binaries are stripped in the package (the build tree keeps its
# debug information).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME palpation)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "Palpation workstation project")
set(CPACK_PACKAGE_CONTACT "Palpation workstation maintainers <palpation-maintainers@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Palpation workstation for robot-assisted minimally invasive surgery")
set(CPACK_PACKAGE_DESCRIPTION
    "Stereo endoscope capture, FBG lateral force, 3-D tool-tip tracking, stiffness mapping and lung-surface "
    "strain for robot-assisted palpation (the da Vinci). Programs: palpation-workstation (Qt GUI) and "
    "palpation (command line); runs on a simulated rig without devices.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_COMPRESSION_TYPE gzip)
set(CPACK_OUTPUT_FILE_PREFIX ${CMAKE_BINARY_DIR}/package)
include(CPack)
